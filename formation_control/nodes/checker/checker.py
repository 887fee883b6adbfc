"""checker: flags every |omega_cmd| > w_max and every wheel saturation as it happens.

Subscribes to every follower's ``cmd_vel`` and ``odom`` and to the leader's command and
odometry. Each violation episode gives one log line when it starts (robot, time, position,
value) and one when it ends; /diagnostics carries one status per robot (``checker: <robot>``:
OK, WARN after wheel saturation, ERROR while or after w_max was exceeded or while a foreign
publisher is on its topics) every ``diagnostics_period`` (lockstep: once every robot's step
before it is in, see diagnostics_due); at shutdown a JSON summary goes to
``summary_path``; ``fail_on_violation`` makes the exit code 1 if any. It also publishes what a
viewer shows: ``/formation/markers`` (slots, polygon, leader, bodies, violations) and per
follower ``/<robot>/formation_error`` (geometry_msgs/Vector3Stamped: e_x, e_y [m] in the world
frame and D [m] in ``vector.z``).

A command counts as the robot's own when it answers one of the robot's states (its stamp is an
odometry stamp, as follower_controller sends them); anything else on the topic is another
publisher's, counted apart (``foreign_commands``) with the publisher named in
``foreign_publishers``.

In realtime the checker requests a DDS deadline (``qos_deadline``, 0.5 s) and an automatic
liveliness lease (``qos_liveliness_lease``, 1 s) on every robot's command and state, as the
formation's nodes offer them: a robot silent for longer than the deadline while its publisher is
still there (a stalled node, a broken link) and a publisher that lost its liveliness (a hung or
killed process) are logged and turn that robot's diagnostics WARN; both are counted in the
summary. A publisher offering less (best effort, no deadline) is still heard through a second,
permissive subscription (one warning per topic), without deadline or liveliness checks.
"""
from __future__ import annotations

import math
import time
from functools import partial
from typing import Any, Callable, Dict, List, Optional, Tuple

import numpy as np

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry, Path
from rclpy.clock import Clock as RclClock, ClockType
from rclpy.node import Node

from formation_control.presentation.checker_line import late_part, rate_part
from formation_control.core.time_mode import time_mode
from formation_control.core.hot_path.received_pose import received_pose_warm_up
from formation_control.core.hot_path.compiled import load_in_background, python_path_taken
from formation_control.core.hot_path.outcome import DONE, NOT_READ
from formation_control.core.inputs.received import AnswerDelays, pose_problem
from formation_control.core.config.json_ready import write_json
from formation_control.core.options.checker_options import CheckerOptions
from formation_control.core.control.separation import SeparationMonitor
from formation_control.core.inputs.stamps import NS_PER_S, yaw_of
from formation_control.nodes.plumbing.cdr_arrays import diagnostic_array_bytes
from formation_control.nodes.plumbing.cdr_readers import (child_frame_id, frame_id,
                                                          header_stamp, NotAMessage,
                                                          odometry_pose, twist_stamped)
from formation_control.nodes.transforms.tf_listener import TfListener
from formation_control.core.inputs.tf_buffer import robot_frame, TransformUnavailable
from formation_control.nodes.checker.diagnostics_due import DiagnosticsDue
from formation_control.nodes.checker.command_watch import CommandJudge
from formation_control.nodes.checker.foreign_publishers import PublisherWatch
from formation_control.nodes.checker.liveness import MonitoredSubscriptions
from formation_control.nodes.checker.separation_watch import SeparationWatch
from formation_control.nodes.checker.formation_views import FormationViews, offer_state
from formation_control.core.config.scenario import Scenario
from formation_control.core.reference.feasibility import check_scenario
from formation_control.core.reference.settle import RearmedPromise
from formation_control.core.reference.factory import make_trajectory
from formation_control.nodes.checker.robot_watch import (envelope_status, robot_status,
                                                         robot_summary, RobotWatch,
                                                         separation_status, summary_line)
from formation_control.core.reference.envelope import EnvelopeWatch
from formation_control.core.topics import (DIAGNOSTICS_TOPIC, LEADER_CMD_TOPIC,
                                           LEADER_ODOM_TOPIC, REFERENCE_PATH_TOPIC)
from formation_control.nodes.plumbing.declared_options import scenario_and_options, scenario_of
from formation_control.nodes.plumbing.qos import LATCHED_QOS, qos_monitoring
from formation_control.nodes.plumbing.runtime import run


#: Realtime: two followers' states are compared when at most this many sample times apart
#: (a robot's states that reach the checker late are compared with the others' of then).
SEPARATION_APART = 3.0


class Checker(Node):
    """Watches the formation's commands against w_max and the wheel limit."""

    OPTIONS = CheckerOptions

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('checker', **kwargs)
        self.options = scenario_and_options(self, self.OPTIONS)
        self.mode = time_mode(self.options.now.time_mode)
        self.scenario = scenario_of(self)
        self.tau = self.scenario.controller.sample_time
        omega_max = self.scenario.robot.omega_max
        followers = self.scenario.follower_names
        self.robots: Dict[str, RobotWatch] = {
            name: RobotWatch(name, omega_max, delays=None if self.mode.stepped
                             else AnswerDelays(self.tau)) for name in ('leader',) + followers}
        # the odometry read and checked in one compiled call (core.hot_path.received_pose),
        # loaded in the background (until then: the Python reader)
        self.read_state: Optional[Callable[..., Any]] = None
        load_in_background(*received_pose_warm_up(), partial(setattr, self, 'read_state'),
                           self.get_logger().warning)
        self.t0 = 0.0                 # the leader's t = 0 [s] (the reference path's stamp)
        # a robot leader (trajectory.type external): watched against its envelope, t = 0 at
        # its first state
        reference = self.scenario.trajectory
        self.envelope = (EnvelopeWatch(reference.max_speed, reference.min_turn_radius)
                         if reference.external else None)
        self.deadline, self.lease = qos_monitoring(self.options.now.qos_deadline,
                                                   self.options.now.qos_liveliness_lease,
                                                   self.mode)
        self.subscriptions_ = MonitoredSubscriptions(self, self.deadline, self.lease)
        self.tf = (TfListener(self, self.options.now.world_frame,
                              self.options.now.transform_timeout)
                   if self.options.now.pose_source == 'tf' else None)
        self.commands = CommandJudge(self, self.robots, self.scenario.robot, self.tau,
                                     lambda: self.t0)
        self._watch_robots(followers)
        # as CDR bytes, only its stamp read (400 message objects held the GIL at t = 0)
        self.create_subscription(Path, REFERENCE_PATH_TOPIC, self._on_reference_path,
                                 LATCHED_QOS, raw=True)
        self.diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 10)
        self.promises = rearmed_promises(self.scenario)
        # the leader's goal x_d(t), where it is fixed (not replanned live, not a robot)
        self.reference = make_trajectory(reference) if 'leader' in self.promises else None
        self.views = FormationViews(self, self.scenario, self.robots,
                                    self.options.now.markers_every, self.options.now.errors_every,
                                    self.mode.joins_by_stamp, self.options.now.world_frame,
                                    self.promises, lambda: self.t0,
                                    int(round(self.tau * NS_PER_S)))
        # separation of the followers: per stamp once all reported (lockstep), else each
        # robot's state as it comes against the others' of its time (realtime)
        self.separation = SeparationMonitor(self.scenario.barrier.separation, followers,
                                            apart=SEPARATION_APART * self.tau)
        self.separation_watch = SeparationWatch(self, self.separation, followers,
                                                self.mode.joins_by_stamp, lambda: self.t0)
        self.diagnostics = self._diagnostics_due(len(followers) >= 2)
        # who publishes each robot's command and state: a publisher replaced by another is a
        # restarted node (checked on the steady clock, also while simulated time stands still)
        self.publishers_watch = PublisherWatch(self, self.robots, followers, lambda: self.t0,
                                               self.mode.sim_time)
        self.commands.only_own_publishes = self.publishers_watch.only_own_publishes
        self.commands.foreign_on_command = self.publishers_watch.foreign_on_command
        self.create_timer(0.2, self._look, clock=RclClock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f'checking {len(self.robots)} robots against w_max = '
                               f'{omega_max:g} rad/s and wheel limit '
                               f'{self.scenario.robot.max_wheel_speed:g} rad/s')

    def _watch_robots(self, followers: Tuple[str, ...]) -> None:
        """Every robot's command and odometry, on monitored subscriptions."""
        watch = self.subscriptions_.watch
        watch(self.robots['leader'], TwistStamped, LEADER_CMD_TOPIC, self._on_cmd_stamped,
              raw=True)
        watch(self.robots['leader'], Odometry, LEADER_ODOM_TOPIC, self._on_odom, raw=True)
        for name in followers:
            if self.options.now.cmd_vel_stamped:
                watch(self.robots[name], TwistStamped, f'/{name}/cmd_vel',
                      self._on_cmd_stamped, raw=True)
            else:
                watch(self.robots[name], Twist, f'/{name}/cmd_vel', self._on_cmd)
            watch(self.robots[name], Odometry, f'/{name}/odom', self._on_odom, raw=True)

    @property
    def incompatible(self) -> List[str]:
        """Topics where a publisher offered less than the monitoring QoS."""
        return sorted(self.subscriptions_.incompatible)

    def _on_odom(self, name: str, data: bytes) -> None:
        """Odometry as CDR bytes: the stamp (which commands answer it) and the position (see
        nodes.plumbing.cdr_readers). A state with a bad field is counted and not used."""
        watch = self.robots[name]
        # compiled: read and checked in one call; anything else (another encoding, a field
        # refused) is judged by the Python reader and checks
        read = self.read_state
        if read is None:
            python_path_taken()
            outcome, stamp, x, y, yaw = NOT_READ, 0, 0.0, 0.0, 0.0
        else:
            outcome, stamp, x, y, yaw = read(np.frombuffer(data, np.uint8), True)
        if outcome != DONE:
            try:
                stamp, x, y, qx, qy, qz, qw = odometry_pose(data)
            except NotAMessage:
                watch.refused_states += 1
                return
            if stamp < 0 or pose_problem(x, y, qx, qy, qz, qw) is not None:
                watch.refused_states += 1
                return
            yaw = yaw_of(qx, qy, qz, qw)
        watch.stamped_state(stamp)
        if watch.delays is not None:
            watch.delays.state(stamp, time.monotonic())
        pose = self._placed(name, data, stamp, float(x), float(y), yaw)
        if pose is None:                  # no chain into the world: the command still counts
            watch.unplaced_states += 1
            watch.echo.published(stamp)
            self.commands.settle_early(watch, stamp)
            return
        watch.placed(stamp, pose[0], pose[1])
        watch.yaw = pose[2]
        watch.echo.published(stamp)
        self.commands.settle_early(watch, stamp)
        if name == 'leader':
            self.views.leader_state(stamp, (float(x), float(y), watch.yaw))
            if self.reference is not None:
                t = stamp / NS_PER_S - self.t0
                gx, gy = self.reference.position(t)
                ex, ey = float(gx) - float(x), float(gy) - float(y)
                offer_state(self, name, self.promises[name], t, math.hypot(ex, ey), ex, ey,
                            watch.yaw)
            if self.envelope is not None:
                self._envelope(stamp, float(x), float(y), watch.yaw)
        else:
            self.views.follower_state(watch, stamp)
            self.separation_watch.position(name, stamp, watch.position)

    def _placed(self, name: str, data: bytes, stamp: int, x: float, y: float,
                yaw: float) -> Optional[Tuple[float, float, float]]:
        """A robot's pose in the world frame: its odometry's (pose_source odom; the
        leader's always, in the world frame by contract), or its base_frame's on the TF tree
        at the odometry stamp (pose_source tf; None when there is no chain)."""
        if self.tf is None or name == 'leader':
            return x, y, yaw
        try:
            return self.tf.pose_of(robot_frame(self.options.now.base_frame, name), frame_id(data),
                                   child_frame_id(data), stamp, x, y, yaw)
        except TransformUnavailable:
            return None

    def _envelope(self, stamp: int, x: float, y: float, yaw: float) -> None:
        """The robot leader's state against its envelope: a line when it leaves it (WARN) and
        one when it is back."""
        assert self.envelope is not None
        if not self.envelope.poses and self.t0 == 0.0:
            self.t0 = stamp / NS_PER_S            # no reference path: t = 0 is its first state
        line = self.envelope.offer(stamp / NS_PER_S - self.t0, x, y, yaw)
        if line is not None and self.envelope.outside:
            self.get_logger().warning(line)
        elif line is not None:        # rclpy: one severity per call site
            self.get_logger().info(line)

    def _on_reference_path(self, data: bytes) -> None:
        stamp = header_stamp(data)
        if stamp >= 0:                                       # readable
            self.t0 = stamp / NS_PER_S                       # the leader's t = 0

    def _on_cmd_stamped(self, name: str, data: bytes) -> None:
        """A TwistStamped as CDR bytes (see nodes.plumbing.cdr_readers); bytes that are none
        are refused."""
        if not self.commands.command_bytes(name, data):      # compiled, for plain bytes
            try:
                stamp, v, omega = twist_stamped(data)
            except NotAMessage:
                self.robots[name].refused += 1
                return
            self.commands.command(name, float(v), float(omega), stamp)
        self.views.commands_in()

    def _look(self) -> None:
        """On the wall clock: who publishes on the robots' topics, an array that waits."""
        self.publishers_watch.look()
        self.diagnostics.look()

    def _on_cmd(self, name: str, msg: Twist) -> None:
        """An unstamped command (cmd_vel_stamped:=false): timed on arrival."""
        self.commands.command(name, float(msg.linear.x), float(msg.angular.z), None)

    def _diagnostics_due(self, separation: bool) -> DiagnosticsDue:
        """/diagnostics: lockstep, each array as of the steps before its stamp (see
        diagnostics_due); realtime, what the checker holds every diagnostics_period."""
        period = self.options.now.diagnostics_period
        due = DiagnosticsDue(self.robots, int(round(self.tau * NS_PER_S)),
                             int(round(period * NS_PER_S)), self._robot_status,
                             (lambda: separation_status(self.separation.report()))
                             if separation else None, self._publish_diagnostics)
        if self.mode.joins_by_stamp:
            self.commands.on_own = due.judged
            self.separation_watch.sampled = due.sampled
        else:
            self.create_timer(period, self._diagnostics_now)
        return due

    def _diagnostics_now(self) -> None:
        """Realtime: the array of now, commands that waited EARLY_WAIT for their state
        decided first."""
        for watch in self.robots.values():
            self.commands.settle_early(watch)
        self.diagnostics.now(self.get_clock().now().nanoseconds)

    def _robot_status(self, watch: RobotWatch) -> DiagnosticStatus:
        return robot_status(watch, self.publishers_watch.by_robot().get(watch.name, []),
                            self.deadline)

    def _publish_diagnostics(self, stamp: int, statuses: List[DiagnosticStatus]) -> None:
        if self.envelope is not None:
            statuses.append(envelope_status(self.envelope))
        # as CDR bytes with zero padding: the same bytes for the same array on every run
        self.diag_pub.publish(diagnostic_array_bytes(stamp, statuses))

    def foreign_publishers(self) -> List[Dict[str, Any]]:
        """Every foreign publisher seen: topic, node, first seen [s since t = 0]."""
        return self.publishers_watch.summary()

    def summary(self) -> Dict[str, Any]:
        """Per-robot summary (what goes to ``summary_path``)."""
        robots = {watch.name: robot_summary(watch) for watch in self.robots.values()}
        for name, r in robots.items():
            promise = self.promises.get(name)
            r['promise'] = None if promise is None else promise.to_dict()
        violating = [n for n, r in robots.items() if r['omega_violation_steps']]
        return {'sample_time': self.tau, 'violating_robots': violating, 'robots': robots,
                'foreign_publishers': self.foreign_publishers(),
                'incompatible_qos_topics': self.incompatible,
                'safety_enabled': self.scenario.barrier.enabled,
                'separation': self.separation.report().to_dict(),
                'leader_envelope': (None if self.envelope is None
                                    else self.envelope.summary())}

    def finish(self) -> int:
        """Log the summary, write it, and return the process exit status."""
        self.commands.settle_all()          # commands still waiting for their state
        summary = self.summary()
        for name, r in summary['robots'].items():
            self.get_logger().info(summary_line(name, r))
            line = promise_line(name, r.get('promise'))
            if r.get('promise') and r['promise']['held'] == 'no':
                self.get_logger().warning(line)
            else:
                self.get_logger().info(line)
        if len(self.scenario.follower_names) >= 2:
            self.get_logger().info('summary ' + self.separation.report().line())
        for part in rate_part(summary) + late_part(summary):   # realtime: slow, or late
            self.get_logger().warning('summary ' + part)
        envelope = summary['leader_envelope']
        if envelope is not None:
            line = (f'summary leader envelope: {len(envelope["episodes"])} episode(s) outside '
                    f'{envelope["max_speed"]:g} m/s and turns >= '
                    f'{envelope["min_turn_radius"]:g} m (fastest '
                    f'{envelope["max_seen_speed"]:.3f} m/s)')
            if envelope['episodes']:
                self.get_logger().warning(line)
            else:
                self.get_logger().info(line)
        for item in summary['foreign_publishers']:
            self.get_logger().warning(f'summary: foreign publisher {item["node"]} on '
                                      f'{item["topic"]} (from t = {item["first_seen"]:.2f} s)')
        path = self.options.now.summary_path
        if path:
            error = write_json(path, summary)
            if error is not None:
                self.get_logger().error(f'cannot write the summary to {path}: {error}')
                return 1
            self.get_logger().info(f'summary written to {path}')
        violated = bool(summary['violating_robots'])
        return 1 if (violated and self.options.now.fail_on_violation) else 0


def rearmed_promises(scenario: Scenario) -> Dict[str, RearmedPromise]:
    """Each robot's re-armed promise, with its b_D and |v_traj^sup| of the feasibility check;
    the leader's only where x_d is fixed (not a plan replanned live, not a robot leader)."""
    report = check_scenario(scenario)
    robot, ctrl = scenario.robot, scenario.controller
    delta = scenario.feasibility.delta_theta
    fixed = not scenario.trajectory.external and scenario.trajectory.type != 'goals'
    return {name: RearmedPromise(b.b_D, robot.v_max, b.v_traj_sup, ctrl.eta_v, delta)
            for name, b in report.bounds.items() if fixed or name != 'leader'}


def promise_line(name: str, promise: Optional[Dict[str, Any]]) -> str:
    """The summary line of a robot's re-armed promise."""
    if promise is None:
        return (f'summary {name}: re-armed promise not watched (its x_d is replanned live or '
                'it is a robot)')
    settle, held = promise['T_D_rearmed'], promise['held']
    out = promise['last_outside_5']
    since = '' if out is None else f', outside (5) last at t = {out:.2f} s'
    if settle is None:
        return f'summary {name}: D <= b_D re-armed: never promised (b_D not reachable){since}'
    if held == 'yes':
        what = f'held (D at most {promise["max_D_after"]:.4g} m)'
    elif held == 'no':
        what = f'BROKEN at t = {promise["broken_at"]:.2f} s'
    else:
        what = 'not reached before the end'
    return (f'summary {name}: D <= b_D = {promise["b_D"]:.4g} m from T_D_rearmed = '
            f'{settle:.2f} s on: {what}{since}')


def main(args: Optional[List[str]] = None) -> None:
    run(Checker, args, exit_code=lambda node: node.finish())


if __name__ == '__main__':
    main()
