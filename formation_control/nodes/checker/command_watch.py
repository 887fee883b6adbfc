"""The checker's verdict on each command: the robot's own or another publisher's, and for its
own, |omega_cmd| > w_max (3) and a wheel at its limit (1), one log line when an episode starts
and one when it ends."""
from __future__ import annotations

import math
import time
from typing import Callable, Dict, Optional

from rclpy.node import Node

from formation_control.core.inputs.episodes import EpisodeTracker
from formation_control.core.inputs.received import CommandOrigin
from formation_control.core.control.kinematics import clamp_wheels
from formation_control.core.config.scenario import RobotParams
from formation_control.core.inputs.stamps import NS_PER_S
from formation_control.nodes.checker.robot_watch import EARLY_LIMIT, EARLY_WAIT, RobotWatch
from formation_control.nodes.plumbing.messages import finite


class CommandJudge:
    """Judges the commands on the topics of ``robots`` (a robot of ``robot``'s limits, sample
    time ``tau`` [s]); ``t0()`` is the run's t = 0 [s]."""

    def __init__(self, node: Node, robots: Dict[str, RobotWatch], robot: RobotParams,
                 tau: float, t0: Callable[[], float]) -> None:
        self.node = node
        self.robots = robots
        self.robot = robot
        self.tau = tau
        self.t0 = t0

    def command(self, name: str, v: float, omega: float, stamp: Optional[int]) -> None:
        """A command on a robot's topic: the robot's own controller's when it answers one of
        the robot's states (see StateEcho), else another publisher's, counted apart. While no
        state of the robot was heard, a command waits for one (EARLY_WAIT at most: a robot
        whose odometry is elsewhere has every command taken as its own)."""
        watch = self.robots[name]
        if stamp is None:
            self._judge(watch, v, omega, stamp, CommandOrigin.OWN)
            return
        # before any state of the robot is heard, a command waits for one as an early one does
        # (on a busy machine a foreign command came before the first state and was taken as
        # the robot's); after EARLY_WAIT it is the robot's own
        verdict = (CommandOrigin.EARLY if watch.echo.newest < 0
                   else watch.echo.classify(stamp))
        if verdict is CommandOrigin.EARLY:
            if len(watch.early) >= EARLY_LIMIT:
                self.settle_early(watch, watch.early[0][2])
            watch.early.append((v, omega, stamp, time.monotonic()))
            return
        self._judge(watch, v, omega, stamp, verdict)

    def settle_early(self, watch: RobotWatch, newest: Optional[int] = None) -> None:
        """Commands that came before the state they answer: decided once that state's time is
        here (``newest`` [ns]) or after EARLY_WAIT."""
        if not watch.early:
            return
        now = time.monotonic()
        waiting = []
        for v, omega, stamp, arrived in watch.early:
            if newest is not None and stamp <= newest:
                self._judge(watch, v, omega, stamp, watch.echo.classify(stamp))
            elif now - arrived > EARLY_WAIT:
                self._judge(watch, v, omega, stamp, CommandOrigin.OWN)
            else:
                waiting.append((v, omega, stamp, arrived))
        watch.early = waiting

    def settle_all(self) -> None:
        """At the end: every command still waiting for its state is taken as the robot's
        own."""
        for watch in self.robots.values():
            for v, omega, stamp, _ in watch.early:
                self._judge(watch, v, omega, stamp, CommandOrigin.OWN)
            watch.early = []

    def _judge(self, watch: RobotWatch, v: float, omega: float, stamp: Optional[int],
               verdict: CommandOrigin) -> None:
        """Count a command as the robot's own (OWN, REPEAT) or a foreign one."""
        if verdict is CommandOrigin.FOREIGN:
            watch.foreign_commands += 1
            if finite(v, omega):
                watch.foreign_max_abs_omega = max(watch.foreign_max_abs_omega, abs(omega))
            if not finite(v, omega) or abs(omega) > watch.omega_max:
                watch.foreign_over_omega_max += 1
            if watch.foreign_commands == 1:
                self.node.get_logger().error(
                    f'{watch.name}: a command that answers none of its states (another '
                    f'publisher; omega = {omega:.6g} rad/s): counted apart as foreign, the '
                    'robot does not follow it')
            return
        self._own(watch, v, omega, stamp)

    def _own(self, watch: RobotWatch, v: float, omega: float, stamp: Optional[int]) -> None:
        if not finite(v, omega):
            # refused by the robot (it stops), but a controller that commanded it broke w_max
            watch.refused += 1
            watch.non_finite_commands += 1
        if stamp is not None:
            t = stamp / NS_PER_S - self.t0()       # since the leader's t = 0 (reference path)
        else:
            t = self.node.get_clock().now().nanoseconds / NS_PER_S - self.t0()
        step = int(round(t / self.tau))
        if stamp is not None:
            if stamp == watch.last_stamp:
                return   # the same command again (lockstep resends on a repeated tick)
            watch.last_stamp = stamp
        watch.commands += 1
        robot = self.robot
        if finite(v, omega):
            watch.max_abs_omega_cmd = max(watch.max_abs_omega_cmd, abs(omega))
            watch.max_abs_v_cmd = max(watch.max_abs_v_cmd, abs(v))
            saturated = clamp_wheels(v, omega, robot.wheel_radius, robot.wheel_base,
                                     robot.max_wheel_speed)[4]
            violation = abs(omega) > watch.omega_max
        else:
            saturated, violation = False, True
        if violation:
            watch.violation_steps.append(step)
            x, y = watch.where(stamp)
            watch.violation_points.append((-1 if stamp is None else stamp, x, y,
                                           abs(omega) if finite(v, omega) else math.inf))
        if saturated:
            watch.saturation_steps += 1
        self._episode(watch, watch.violation_track, True, violation, t, step, abs(omega),
                      f'|omega_cmd| = {abs(omega):.3f} rad/s > w_max = {watch.omega_max:g} rad/s',
                      stamp)
        self._episode(watch, watch.saturation_track, False, saturated, t, step, abs(omega),
                      f'wheel saturation (v_cmd = {v:.3f} m/s, omega_cmd = {omega:.3f} rad/s)',
                      stamp)

    def _episode(self, watch: RobotWatch, track: EpisodeTracker, violation: bool,
                 holds: bool, t: float, step: int, value: float, what: str,
                 stamp: Optional[int]) -> None:
        """One command's sample of a condition: a line when an episode starts and one when it
        ends; placed at the state the command answers (``stamp``) where it is known."""
        x, y = watch.where(stamp)
        change = track.sample(holds, t, step, value, x, y)
        if change == 'start':
            line = f'{watch.name}: {what} at t = {t:.2f} s, position ({x:.3f}, {y:.3f})'
            # one call site per severity: rclpy refuses a call site whose severity changes
            if violation:
                self.node.get_logger().error(line)
            else:
                self.node.get_logger().warning(line)
        elif change == 'end':
            episode = track.episodes[-1]
            label = 'w_max' if violation else 'the wheel limit'
            self.node.get_logger().info(f'{watch.name}: back within {label} at t = {t:.2f} s '
                                        f'after {episode.steps} steps (peak '
                                        f'{episode.peak:.3f} rad/s)')
