"""robot_sim: one simulated differential-drive robot, kinematics (34) with wheel clamping (1).

Holds the last cmd_vel over each sample period, clips the wheel speeds to max_wheel_speed,
integrates with the exact step and publishes ``odom`` (pose + applied twist), ``joint_states``
(``wheel_left_joint``, ``wheel_right_joint``: wheel angles and applied speeds),
``wheel_commands`` (the same joints, the commanded speeds before the clamp), ``/tf`` and a
thinned ``path``. realtime: a timer at 1/tau, a command older than ``cmd_vel_timeout`` stops the
robot. lockstep: the command stamped t_k moves the pose from t_k to t_k+1, published on the
/clock tick t_k+1. The robot follows only commands that answer its own odometry
(``cmd_vel_source``).
"""
from __future__ import annotations

from functools import partial
from typing import Any, Callable, List, Optional, Sequence, Union

from geometry_msgs.msg import Twist, TwistStamped
from rclpy.clock import Clock as RclClock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

import numpy as np

from formation_control.core.time_mode import time_mode
from formation_control.core.hot_path.compiled import load_in_background, python_path_taken
from formation_control.core.hot_path.outcome import DONE
from formation_control.core.hot_path.robot_path import stamped_command_warm_up
from formation_control.core.inputs.received import StateEcho
from formation_control.core.control.kinematics import DiffDriveState
from formation_control.core.options.robot_sim_options import RobotSimOptions
from formation_control.core.inputs.stamps import NS_PER_S
from formation_control.nodes.plumbing.cdr_readers import header_stamp, NotAMessage, twist_stamped
from formation_control.nodes.plumbing.logs import OnceLogger
from formation_control.nodes.plumbing.messages import ClockNow, time_msg
from formation_control.nodes.plumbing.declared_options import (scenario_and_options, scenario_of,
                                                               StartupError)
from formation_control.nodes.plumbing.qos import (CLOCK_QOS, control_qos, qos_monitoring,
                                                  STATE_QOS, with_monitoring)
from formation_control.nodes.plumbing.runtime import run
from formation_control.nodes.robot_sim.command_source import CommandFilter
from formation_control.nodes.robot_sim.robot_outputs import SimOutputs
from formation_control.nodes.robot_sim.schedules import (LockstepSteps, RealtimeSteps, Step,
                                                         WheelCommand)
from formation_control.core.topics import CLOCK_TOPIC

#: joint_states_every = 0 (the default): every step up to this many followers ...
JOINT_STATES_ALL_UP_TO = 10
#: ... and every this many steps in a larger formation.
JOINT_STATES_LARGE_EVERY = 10
#: A team's robots together look up their command topic's publishers at most this often [1/s]
#: (each robot once a second up to this many robots).
PUBLISHER_LOOKS_PER_SECOND = 10.0


class RobotSim(Node):
    """Simulated robot in namespace /<name>."""

    OPTIONS = RobotSimOptions

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('robot_sim', **kwargs)
        self._read_options()
        followers = self.scenario.follower_names
        assert self.scenario.formation is not None          # it has followers
        self.state = DiffDriveState(*self.scenario.formation.initial_poses[
            followers.index(self.name)])
        self.robot = self.scenario.robot
        self.tau = self.scenario.controller.sample_time
        self.tau_ns = int(round(self.tau * NS_PER_S))
        self.warn = OnceLogger(self.get_logger().warning)
        self.echo = StateEcho()
        self.now_ns = ClockNow(self.get_clock())      # realtime: each step's time [ns]
        # the time mode's schedule, chosen here once: what a command and a tick do
        self.schedule: Union[LockstepSteps, RealtimeSteps] = (
            LockstepSteps(self.name, self.tau, self.tau_ns, self.warn) if self.mode.stepped else
            RealtimeSteps(self.name, self.tau, self.cmd_timeout,
                          self.now_ns, self.warn,
                          self.get_logger().info))
        self._connect(len(followers))
        s = self.state
        self.get_logger().info(
            f'{self.name}: start ({s.x:.3f}, {s.y:.3f}, {s.theta:.3f}), wheel limit '
            f'{self.robot.max_wheel_speed:g} rad/s, tau = {self.tau} s, {self.mode}, cmd_vel '
            f'{"TwistStamped" if self.stamped else "Twist"}')

    def _read_options(self) -> None:
        """The options and the scenario (StartupError when refused)."""
        default_name = self.get_namespace().strip('/').split('/')[-1]
        self.options = scenario_and_options(self, self.OPTIONS, {'robot_name': default_name})
        self.mode = time_mode(self.options.now.time_mode)
        self.stamped = self.options.now.cmd_vel_stamped
        self.cmd_timeout = self.options.now.cmd_vel_timeout
        self.name = self.options.now.robot_name
        self.scenario = scenario_of(self)
        followers = self.scenario.follower_names
        if self.name not in followers:
            raise StartupError(f'robot_name = {self.name!r}: not in formation.followers '
                               f'{list(followers)} (run in namespace /<follower>)')
        if self.mode.needs_stamped_commands and not self.stamped:
            raise StartupError(f'cmd_vel_stamped = False: {self.mode} needs stamped commands')

    def _connect(self, team_size: int) -> None:
        """The outputs, the command filter, the subscriptions and what drives a step."""
        every = self.options.now.joint_states_every or (
            JOINT_STATES_LARGE_EVERY if team_size > JOINT_STATES_ALL_UP_TO else 1)
        offered = with_monitoring(STATE_QOS, *qos_monitoring(
            self.options.now.qos_deadline, self.options.now.qos_liveliness_lease, self.mode))
        self.outputs = SimOutputs(self, self.name, self.state, offered, STATE_QOS,
                                  self.options.now.serialized_publish, self.options.now.tf_every,
                                  every)
        # lockstep follows only answers: a step's command must be the one of that step
        follow_any = self.options.now.cmd_vel_source == 'any' and self.mode.follows_any_command
        self.commands = CommandFilter(self, self.name, self.robot, self.echo, self.warn,
                                      self.stamped, follow_any)
        self.dropped = self.commands.dropped           # commands not applied, by reason
        self.serialized = self.options.now.serialized_publish
        r = self.robot
        self.wheels = (float(r.wheel_radius), float(r.wheel_base), float(r.max_wheel_speed))
        self.command_limits = (float(r.wheel_limit_linear_speed),
                               float(r.wheel_limit_angular_speed))
        self.read_command: Optional[Callable[..., Any]] = None   # loaded in the background
        load_in_background(*stamped_command_warm_up(self.command_limits),
                           partial(setattr, self, 'read_command'), self.outputs._failed)
        if self.stamped:    # raw: read from the CDR bytes (nodes.plumbing.cdr_readers)
            self.create_subscription(TwistStamped, 'cmd_vel', self._on_cmd_stamped,
                                     control_qos(self.mode), raw=True)
        else:
            self.create_subscription(Twist, 'cmd_vel', self._on_cmd, control_qos(self.mode))
        # one graph query per robot a second, fewer in a large team (a foreign publisher's
        # commands are dropped at once anyway; this only names it): with 50 robots in a
        # process, 50 queries a second of a 200-node graph took 5 % of it
        self.create_timer(max(1.0, team_size / PUBLISHER_LOOKS_PER_SECOND),
                          self.commands.check_publishers,
                          clock=RclClock(clock_type=ClockType.STEADY_TIME))
        # what drives a step: the lockstep clock, or a timer at 1/tau
        if self.mode.stepped:
            self.create_subscription(Clock, CLOCK_TOPIC, self._on_clock, CLOCK_QOS, raw=True)
        else:
            self.create_timer(self.tau, self._on_timer)

    @property
    def x(self) -> float:
        """The pose held: x [m] (``state`` holds the rest)."""
        return self.state.x

    @property
    def y(self) -> float:
        """y [m]."""
        return self.state.y

    @property
    def theta(self) -> float:
        """Heading [rad], continuous."""
        return self.state.theta

    @property
    def v(self) -> float:
        """The linear speed applied over the last step [m/s]."""
        return self.state.v

    # --- input: each gives the schedule a command or a tick and takes the steps it returns -
    def _on_cmd_stamped(self, data: bytes) -> None:
        read = self.read_command
        if read is None:
            python_path_taken()
        else:
            outcome, stamp, v, omega = read(np.frombuffer(data, np.uint8), *self.command_limits)
            if outcome == DONE and not self.warn.episodes.active:
                # compiled: read and checked (no episode open, so no line is due)
                if self.commands.from_own_controller(stamp):
                    self._take_steps(self.schedule.take_command((v, omega), stamp))
                return
        try:
            stamp, v, omega = twist_stamped(data)
        except NotAMessage:
            self.dropped['refused'] += 1
            return
        self._take(float(v), float(omega), stamp)

    def _on_cmd(self, msg: Twist) -> None:
        """An unstamped command (cmd_vel_stamped:=false; realtime only)."""
        self._take(float(msg.linear.x), float(msg.angular.z), None)

    def _take(self, v: float, omega: float, stamp: Optional[int]) -> None:
        if stamp is not None and not self.commands.from_own_controller(stamp):
            return
        command: WheelCommand = (v, omega) if self.commands.valid(v, omega) else (0.0, 0.0)
        self._take_steps(self.schedule.take_command(command, stamp))

    def _on_clock(self, data: bytes) -> None:
        """A /clock tick as CDR bytes (only its time is read, see nodes.plumbing.cdr_readers)."""
        stamp = header_stamp(data)
        if stamp >= 0:
            assert isinstance(self.schedule, LockstepSteps)
            self._take_steps(self.schedule.take_tick(stamp))

    def _on_timer(self) -> None:
        """realtime: a step over the time since the last tick, the state stamped now."""
        # ints, not rclpy Time arithmetic: 50 robots at 100 Hz
        self._take_steps(self.schedule.take_tick(self.now_ns()))

    # --- one step --------------------------------------------------------------------------
    def _take_steps(self, steps: Sequence[Step]) -> None:
        """Each step (34) in order, and the state after it published: a command answering its
        stamp is the robot's own from then on. serialized_publish: one compiled call a step."""
        compiled = self.serialized and self.outputs.step_and_encode is not None
        for step in steps:
            self.echo.published(step.stamp)
            if compiled:
                self.outputs.step_and_publish(step.stamp, step.command, step.seconds,
                                              self.wheels)
                continue
            if step.command is not None:
                r = self.robot
                self.state.step(step.command[0], step.command[1], step.seconds,
                                r.wheel_radius, r.wheel_base, r.max_wheel_speed)
            self.outputs.publish(time_msg(step.stamp))


def main(args: Optional[List[str]] = None) -> None:
    run(RobotSim, args)


if __name__ == '__main__':
    main()
