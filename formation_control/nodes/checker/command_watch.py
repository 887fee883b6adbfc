"""The checker's verdict on each command: the robot's own or another publisher's, and for its
own, |omega_cmd| > w_max (3) and a wheel at its limit (1), one log line when an episode starts
and one when it ends."""
from __future__ import annotations

import math
import time
from functools import partial
from typing import Any, Callable, Dict, Optional, Tuple

import numpy as np
from rclpy.node import Node

from formation_control.core.hot_path.checker_path import judged_command_warm_up
from formation_control.core.hot_path.compiled import load_in_background, python_path_taken
from formation_control.core.hot_path.outcome import DONE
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
        # a command read and judged in one compiled call (core.hot_path.checker_path), loaded
        # in the background (until then: the Python reader)
        self.judge: Optional[Callable[..., Any]] = None
        # as floats: a call of other types would compile again
        self.wheels = (float(robot.wheel_radius), float(robot.wheel_base),
                       float(robot.max_wheel_speed))
        #: told of each robot whose command was judged its own (lockstep: diagnostics_due)
        self.on_own: Optional[Callable[[RobotWatch], None]] = None
        #: whether only the robot's own controller publishes its command now (the checker's
        #: PublisherWatch): a command answering none of its states then answers one the
        #: checker never received
        self.only_own_publishes: Callable[[str], bool] = lambda name: False
        #: whether another node publishes, or published, the robot's command (PublisherWatch):
        #: a command whose state never comes is then not taken as the robot's own
        self.foreign_on_command: Callable[[str], bool] = lambda name: False
        load_in_background(*judged_command_warm_up(), partial(setattr, self, 'judge'),
                           node.get_logger().warning)

    def command_bytes(self, name: str, data: bytes) -> bool:
        """A command's CDR bytes on a robot's topic, read and judged by the compiled call and
        then taken as :meth:`command` takes it; False, with nothing done, for bytes it cannot
        take (another encoding, a value not finite) or before it is loaded: the caller reads
        them in Python."""
        judge = self.judge
        if judge is None:
            python_path_taken()
            return False
        outcome, stamp, v, omega, over, saturated = judge(
            np.frombuffer(data, np.uint8), float(self.robots[name].omega_max), *self.wheels)
        if outcome != DONE:
            return False
        self.command(name, v, omega, stamp, (over, saturated))
        return True

    def command(self, name: str, v: float, omega: float, stamp: Optional[int],
                judged: Optional[Tuple[bool, bool]] = None) -> None:
        """A command on a robot's topic: the robot's own controller's when it answers one of
        the robot's states (see StateEcho), else another publisher's, counted apart. While no
        state of the robot was heard, a command waits for one (EARLY_WAIT at most: a robot
        whose odometry is elsewhere has every command taken as its own). ``judged``: see
        :meth:`_own`."""
        watch = self.robots[name]
        if stamp is None:
            self._judge(watch, v, omega, stamp, CommandOrigin.OWN, judged)
            return
        if watch.delays is not None:
            watch.delays.command(stamp, time.monotonic())
        # before any state of the robot is heard, a command waits for one as an early one does
        # (on a busy machine a foreign command came before the first state and was taken as
        # the robot's); after EARLY_WAIT it is the robot's own
        verdict = (CommandOrigin.EARLY if watch.echo.newest < 0
                   else self._origin(watch, stamp))
        if verdict is CommandOrigin.EARLY:
            if len(watch.early) >= EARLY_LIMIT:
                self.settle_early(watch, watch.early[0][2])
            watch.early.append((v, omega, stamp, time.monotonic()))
            return
        self._judge(watch, v, omega, stamp, verdict, judged)

    def settle_early(self, watch: RobotWatch, newest: Optional[int] = None) -> None:
        """Commands that came before the state they answer: decided once that state's time is
        here (``newest`` [ns]) or after EARLY_WAIT."""
        if not watch.early:
            return
        now = time.monotonic()
        waiting = []
        for v, omega, stamp, arrived in watch.early:
            if newest is not None and stamp <= newest:
                self._judge(watch, v, omega, stamp, self._origin(watch, stamp))
            elif now - arrived > EARLY_WAIT:
                self._judge(watch, v, omega, stamp, self._unanswered(watch))
            else:
                waiting.append((v, omega, stamp, arrived))
        watch.early = waiting

    def settle_all(self) -> None:
        """At the end: every command still waiting for its state is taken as the robot's
        own."""
        for watch in self.robots.values():
            for v, omega, stamp, _ in watch.early:
                self._judge(watch, v, omega, stamp, self._unanswered(watch))
            watch.early = []

    def _unanswered(self, watch: RobotWatch) -> CommandOrigin:
        """A command newer than every state, whose state did not come: the robot's own (a
        violation is never hidden for want of a state), unless another node publishes, or
        published, on its topic: then foreign (counted apart, its |omega| against w_max
        too). A foreign flood stamped ahead of the states was judged the robot's own once it
        had waited EARLY_WAIT, and at the end of a run."""
        return (CommandOrigin.FOREIGN if self.foreign_on_command(watch.name)
                else CommandOrigin.OWN)

    def _judge(self, watch: RobotWatch, v: float, omega: float, stamp: Optional[int],
               verdict: CommandOrigin, judged: Optional[Tuple[bool, bool]] = None) -> None:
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
        self._own(watch, v, omega, stamp, judged)
        if self.on_own is not None:
            self.on_own(watch)

    def _origin(self, watch: RobotWatch, stamp: int) -> CommandOrigin:
        """Whose the command stamped ``stamp`` [ns] is, by the robot's states
        (StateEcho.classify); one that answers none of them while only the robot's own
        controller publishes answers a state the checker never received (:meth:`_state_lost`)."""
        verdict = watch.echo.classify(stamp)
        if verdict is CommandOrigin.FOREIGN and self.only_own_publishes(watch.name):
            return self._state_lost(watch, stamp)
        return verdict

    def _state_lost(self, watch: RobotWatch, stamp: int) -> CommandOrigin:
        """A command stamped ``stamp`` [ns] answers no state the checker received while only
        the robot's own controller publishes: the state was lost on the way to the checker
        (a machine short of CPU; the bag lacks it too). The robot follows the command (it
        published that state), so it is judged as the robot's own and counted."""
        watch.commands_without_state += 1
        if sum(w.commands_without_state for w in self.robots.values()) == 1:    # the first
            self.node.get_logger().warning(
                f'{watch.name}: a command answers a state that never reached the checker (lost '
                'on the way: a machine short of CPU?); only its own controller publishes, so '
                "it is judged as the robot's own; such commands are counted per robot "
                '(commands_without_state)')
        watch.echo.published(stamp)
        return watch.echo.classify(stamp)

    def _own(self, watch: RobotWatch, v: float, omega: float, stamp: Optional[int],
             judged: Optional[Tuple[bool, bool]] = None) -> None:
        """The robot's own command: counted, judged against w_max (3) and the wheel limit
        (1) (``judged``: (over w_max, saturated) as ``judged_command`` found them, for a
        finite command), and its episodes sampled."""
        finite_command = judged is not None or finite(v, omega)
        if not finite_command:
            # refused by the robot (it stops), but a controller that commanded it broke w_max
            watch.refused += 1
            watch.non_finite_commands += 1
        if stamp is not None:
            if stamp == watch.last_stamp:
                return   # the same command again (lockstep resends on a repeated tick)
            watch.last_stamp = stamp
        watch.commands += 1
        if finite_command:
            watch.max_abs_omega_cmd = max(watch.max_abs_omega_cmd, abs(omega))
            watch.max_abs_v_cmd = max(watch.max_abs_v_cmd, abs(v))
            if judged is None:
                robot = self.robot
                judged = (abs(omega) > watch.omega_max,
                          clamp_wheels(v, omega, robot.wheel_radius, robot.wheel_base,
                                       robot.max_wheel_speed)[4])
            violation, saturated = judged
        else:
            saturated, violation = False, True
        if not (violation or saturated or watch.violation_track.active
                or watch.saturation_track.active):
            return            # no episode starts or ends: nothing more to note
        if stamp is not None:
            t = stamp / NS_PER_S - self.t0()       # since the leader's t = 0 (reference path)
        else:
            t = self.node.get_clock().now().nanoseconds / NS_PER_S - self.t0()
        step = int(round(t / self.tau))
        if violation:
            watch.violation_steps.append(step)
            x, y = watch.where(stamp)
            watch.violation_points.append((-1 if stamp is None else stamp, x, y,
                                           abs(omega) if finite_command else math.inf))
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
