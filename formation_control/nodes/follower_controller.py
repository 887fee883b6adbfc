"""follower_controller: the controller (40), (41) of one follower on its slot (35), (36).

Subscribes to /formation/leader_pose and its own ``odom``; publishes ``cmd_vel``. The slot comes
from the formation (by follower name) and can be changed at run time with the parameters
``slot_radius`` + ``slot_angle`` or ``slot_offset`` [x, y] (validated; a refused value leaves the
old slot in force). realtime: one command per odom message, with the newest leader pose; a leader
silent for longer than ``leader_timeout`` makes the follower command zero, and the estimator (7)
restarts when it returns. lockstep: the command for t_k is computed once both the leader pose
and the odom stamped t_k are here, steps strictly in order.

With ``safety.enabled`` the command goes through the collision-avoidance filter
(formation_control.core.safety) against the other followers' poses, read from their
``/<follower>/odom``: in lockstep those stamped t_k (the step waits for them), in realtime the
newest ones, each taken as having moved as fast as it can since.
"""
from __future__ import annotations

import math
import time
from functools import partial
from typing import Any, Callable, List, Optional, Tuple

from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
from nav_msgs.msg import Odometry
from tf2_msgs.msg import TFMessage
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter

from formation_control.core.controller import TrackingController, unwrap_against
from formation_control.core.errors import ParameterError
from formation_control.core.formation import changed_slot, slot_goal
from formation_control.core.frames import IDENTITY, OdomFrames, check_origin, odom_to_world
from formation_control.core.inputs import PoseGate, pose_problem, stamp_problem
from formation_control.core.leader_predictor import LeaderPredictor
from formation_control.core.lockstep_inbox import LockstepInbox
from formation_control.core.neighbours import NeighbourPoses
from formation_control.core.params import lookahead_speed
from formation_control.core.safety import compiled_safety_filter
from formation_control.nodes.cdr import (TwistStampedWriter, TwistWriter, frame_id,
                                         odometry_pose, pose_stamped)
from formation_control.core.stamps import NS_PER_S, yaw_of
from formation_control.nodes.graph import LEADER_POSE_TOPIC, WORLD_FRAME
from formation_control.nodes.logs import OnceLogger
from formation_control.nodes.messages import finite, ns_to_step, time_msg
from formation_control.nodes.parameters import (declare, declare_scenario,
                                                declare_serialized_publish, scenario_of,
                                                StartupError, time_mode_of)
from formation_control.nodes.qos import (control_qos, declare_qos_monitoring, state_qos,
                                         with_monitoring)
from formation_control.nodes.runtime import run
from formation_control.nodes.visuals import (TF_STATIC_LISTEN_QOS, TF_STATIC_QOS,
                                             TF_STATIC_TOPIC, tf_message, transform)


Pose = Tuple[float, float, float]


def _as_given(x: float, y: float, yaw: float) -> Pose:
    """A pose already in the world frame (the leader's)."""
    return x, y, yaw


def _neighbour(name: str) -> str:
    """The input key of neighbour ``name`` (no follower name holds a space: no clash with the
    keys 'leader' and 'own')."""
    return f'neighbour {name}'


class FollowerController(Node):
    """Controller of follower /<name>."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('follower_controller', **kwargs)
        declare_scenario(self)
        self.mode = time_mode_of(self)
        default_name = self.get_namespace().strip('/').split('/')[-1]
        self.name = declare(self, 'robot_name', default_name,
                            'follower name in formation.followers (default: the namespace)')
        self.stamped = declare(self, 'cmd_vel_stamped', True,
                               'publish geometry_msgs/TwistStamped (false: Twist)')
        alias = self.declare_parameter(
            'enable_stamped_cmd_vel', None, ParameterDescriptor(
                description="nav2's name for cmd_vel_stamped (wins when given)",
                dynamic_typing=True, read_only=True)).value
        if alias is not None:
            if not isinstance(alias, bool):
                raise StartupError(f'enable_stamped_cmd_vel = {alias!r}: must be true or false')
            self.stamped = alias
        origin = declare(self, 'odom_origin', [0.0, 0.0, 0.0],
                         "pose [x m, y m, yaw rad] of this robot's odom frame in the "
                         "formation's world frame: its odometry is in that frame (a robot "
                         'the formation did not start; robot_sim: [0, 0, 0])')
        try:
            self.odom_origin = check_origin('odom_origin', list(origin))
        except ParameterError as exc:
            raise StartupError(str(exc)) from exc
        self.leader_timeout = declare(self, 'leader_timeout', 0.5,
                                      'realtime: command zero when the leader pose is older [s]',
                                      0.0, 3600.0)
        rate_limit = declare(self, 'theta_d_rate_limit', 'auto',
                             'keep |theta_d_hat| of (7) within Omega_max, so |omega_cmd| <= '
                             'w_max by construction: on, off, auto (on in realtime, off in '
                             'lockstep: the paper-exact contract)')
        if rate_limit not in ('auto', 'on', 'off'):
            raise StartupError(f'theta_d_rate_limit = {rate_limit!r}: must be auto, on or off')
        self.scenario = scenario_of(self)
        followers = self.scenario.follower_names
        if self.name not in followers:
            raise StartupError(f'robot_name = {self.name!r}: not in formation.followers '
                               f'{list(followers)} (run in namespace /<follower>)')
        assert self.scenario.formation is not None          # it has followers
        slot = self.scenario.formation.slots[followers.index(self.name)]
        declare(self, 'slot_radius', slot.radius, 'slot distance R_f from the leader [m] (35)',
                0.0, 1e6)
        declare(self, 'slot_angle', slot.angle, 'slot angle alpha_i [rad] (35)',
                -4.0 * math.pi, 4.0 * math.pi)
        declare(self, 'slot_offset', [0.0, 0.0],
                'slot as [x, y] in the leader frame [m]; overrides radius/angle when set at '
                'run time')
        self.slot = slot
        robot, ctrl = self.scenario.robot, self.scenario.controller
        self.tau_ns = int(round(ctrl.sample_time * NS_PER_S))
        limited = rate_limit == 'on' or (rate_limit == 'auto' and self.mode == 'realtime')
        self.controller = TrackingController(robot.v_max, robot.omega_max, ctrl.eta_v,
                                             ctrl.eta_omega, ctrl.omega_margin,
                                             ctrl.sample_time,
                                             rate_limit=ctrl.omega_margin if limited
                                             else math.inf)
        self.log = OnceLogger(self.get_logger().warning)
        #: how often the estimator (7) restarted (a leader back from silence, a pose jump)
        self.estimator_restarts = 0
        self.heading: Optional[float] = None          # continuous heading from odom yaws
        self.last_command_stamp: Optional[int] = None  # realtime: (7) over the real interval
        # one pose stream per input, whoever else publishes on the topic
        self.gates = {key: PoseGate(robot.v_max, robot.omega_max) for key in ('leader', 'own')}
        self.refused = {'leader': 0, 'own': 0, 'neighbours': 0}   # messages not used, per input
        odom_topic = self.resolve_topic_name('odom')
        self.publisher_counts = {                           # publishers per input topic, now
            'leader': lambda: self.count_publishers(LEADER_POSE_TOPIC),
            'own': lambda: self.count_publishers(odom_topic)}
        self.barrier = self.scenario.barrier
        others = [other for other in followers if other != self.name]
        self.neighbours = NeighbourPoses(
            others, lookahead_speed(robot.v_max, robot.omega_max, self.barrier.lookahead),
            max(self.leader_timeout, 10.0 * ctrl.sample_time)) if self.barrier.enabled else None
        if self.neighbours is not None:
            # compiled (or loaded from numba's cache) before the node subscribes to anything:
            # a lockstep clock must not tick while a follower still compiles
            self.safety_filter = compiled_safety_filter()
            self._filtered(0.0, 0.0, (0.0, 0.0, 0.0), *self.neighbours.newest(0))
        # the time mode, chosen here once: what a leader pose and an odometry message do
        self.predictor = LeaderPredictor(robot.v_max, robot.omega_max, ctrl.sample_time,
                                         self.leader_timeout)
        self.inbox = LockstepInbox(self.neighbours)
        lockstep = self.mode == 'lockstep'
        self._take_leader = self._lockstep_leader if lockstep else self._realtime_leader
        self._take_own = self._lockstep_own if lockstep else self._realtime_own
        self._take_neighbour = self._lockstep_neighbour if lockstep else self._realtime_neighbour

        offered = with_monitoring(state_qos(self.mode), *declare_qos_monitoring(self, self.mode))
        self.serialized = declare_serialized_publish(self)
        self.cmd_writer = TwistStampedWriter(f'{self.name}/base_link')
        self.twist_writer = TwistWriter()
        self.cmd_pub = self.create_publisher(TwistStamped if self.stamped else Twist, 'cmd_vel',
                                             offered)
        self.create_subscription(PoseStamped, LEADER_POSE_TOPIC, self._on_leader,
                                 control_qos(self.mode), raw=True)

        # raw: the pose is read from the CDR bytes (formation_control.nodes.cdr), 40x cheaper
        self.create_subscription(Odometry, 'odom', self._on_odom, control_qos(self.mode),
                                 raw=True)
        if self.neighbours is not None:
            # the neighbours' odom frames in the world frame, as their controllers announce
            # them (odom_origin -> /tf_static): a robot the formation did not start is seen
            # where it is
            self.frames = OdomFrames(WORLD_FRAME)
            self.create_subscription(TFMessage, TF_STATIC_TOPIC, self._on_tf_static,
                                     TF_STATIC_LISTEN_QOS)
            for other in others:
                topic = f'/{other}/odom'
                self.gates[_neighbour(other)] = PoseGate(robot.v_max, robot.omega_max)
                self.publisher_counts[_neighbour(other)] = partial(self.count_publishers, topic)
                self.create_subscription(Odometry, topic, partial(self._on_neighbour, other),
                                         control_qos(self.mode), raw=True)
            self.get_logger().info(
                f'{self.name}: collision avoidance on (r = {self.barrier.robot_radius:g} m, '
                f'l = {self.barrier.lookahead:g} m, gamma = {self.barrier.gamma:g} 1/s, '
                f'range {self.barrier.sensing_range:g} m) against {", ".join(others) or "nobody"}')
        self.add_on_set_parameters_callback(self._on_set_parameters)
        # /tf_static: world -> the robot's odom frame, from odom_origin (REP-105); the frame is
        # <robot>/odom until the robot's odometry names its own (a robot it did not start)
        self.tf_static_pub = self.create_publisher(TFMessage, TF_STATIC_TOPIC, TF_STATIC_QOS)
        self.odom_frame = ''
        self.heard_odom = False
        self._publish_odom_origin(f'{self.name}/odom')
        self.get_logger().info(f'{self.name}: slot R = {slot.radius:g} m, alpha = '
                               f'{slot.angle:.4f} rad, {self.mode}')

    # --- run-time slot changes -------------------------------------------------------------
    def _on_set_parameters(self, params: List[Parameter]) -> SetParametersResult:
        """Validate a run-time slot change; a refused value keeps the old slot in force."""
        new_slot, reason = changed_slot(self.slot, [(p.name, p.value) for p in params])
        if reason:
            self.get_logger().warning(f'{self.name}: refused: {reason}; slot unchanged '
                                      f'(R = {self.slot.radius:g} m, alpha = '
                                      f'{self.slot.angle:.4f} rad)')
            return SetParametersResult(successful=False, reason=reason)
        if new_slot is not None:
            self.slot = new_slot
            self.get_logger().info(f'{self.name}: new slot R = {new_slot.radius:g} m, alpha = '
                                   f'{new_slot.angle:.4f} rad')
        return SetParametersResult(successful=True)

    # --- inputs ----------------------------------------------------------------------------
    def _checked(self, key: str, counter: str, what: str, stamp: int, x: float, y: float,
                 qx: float, qy: float, qz: float, qw: float,
                 to_world: Callable[[float, float, float], Pose]) -> Optional[Tuple[Pose, str]]:
        """A received pose (the leader's, the own odometry, a neighbour's) in the world frame
        (``to_world`` maps it there) and its gate's verdict, or None when it is refused, counted
        in ``refused[counter]``: a bad field, or another publisher's (see PoseGate). Never
        raises."""
        problem = stamp_problem(stamp) or pose_problem(x, y, qx, qy, qz, qw)
        if problem is None:
            pose = to_world(float(x), float(y), yaw_of(qx, qy, qz, qw))
            verdict = self.gates[key].offer(pose, stamp, self.publisher_counts[key])
            if verdict in ('take', 'jump'):
                self.log.clear(f'bad_{key}', f'{self.name}: {what} usable again',
                               self.get_logger().info)
                return pose, verdict
            problem = ('not newer than the last one, while several nodes publish it'
                       if verdict == 'stale' else 'out of reach of the last one, while several '
                       'nodes publish it: another publisher\'s')
        self.refused[counter] += 1
        self.log.start(f'bad_{key}', f'{self.name}: refused {what} ({x}, {y}, q = [{qx}, '
                       f'{qy}, {qz}, {qw}], stamp {stamp / NS_PER_S:.9f} s): {problem}; '
                       'keeping the last good one')
        return None

    def _publish_odom_origin(self, frame: str) -> None:
        """/tf_static world -> ``frame`` (the robot's odom frame) at ``odom_origin``."""
        if not frame or frame == self.odom_frame:
            return
        self.odom_frame = frame
        x, y, yaw = self.odom_origin
        self.tf_static_pub.publish(tf_message([transform(
            WORLD_FRAME, frame, self.get_clock().now().to_msg(), x, y, yaw)]))

    def _own_pose(self, pose: Pose) -> Pose:
        # continuous heading: the controller compares it with the unwrapped theta_d
        yaw = pose[2]
        self.heading = yaw if self.heading is None else unwrap_against(yaw, self.heading)
        return pose[0], pose[1], self.heading

    def _on_leader(self, data: bytes) -> None:
        """The leader pose as CDR bytes (read by formation_control.nodes.cdr)."""
        msg = pose_stamped(data)
        checked = self._checked('leader', 'leader', 'leader pose', msg[0], msg[1], msg[2],
                                *msg[4:8], _as_given)
        if checked is not None:
            self._take_leader(msg[0], *checked)

    def _on_odom(self, data: bytes) -> None:
        odom = odometry_pose(data)
        if not self.heard_odom:                 # the robot's own name for its odom frame
            self.heard_odom = True
            self._publish_odom_origin(frame_id(data))
        checked = self._checked('own', 'own', 'odometry', odom[0], *odom[1:], self._own_to_world)
        if checked is not None:
            self._take_own(odom[0], *checked)

    def _on_neighbour(self, name: str, data: bytes) -> None:
        """Another follower's odometry (safety on): a pose the filter keeps clear of."""
        odom = odometry_pose(data)
        checked = self._checked(_neighbour(name), 'neighbours', f'odometry of neighbour {name}',
                                odom[0], *odom[1:], partial(self.frames.to_world, frame_id(data)))
        if checked is not None:
            self._take_neighbour(name, odom[0], checked[0])

    def _own_to_world(self, x: float, y: float, yaw: float) -> Pose:
        """The own odometry (in this robot's odom frame, at ``odom_origin``) in the world."""
        if self.odom_origin == IDENTITY:
            return x, y, yaw
        return odom_to_world(self.odom_origin, x, y, yaw)

    def _on_tf_static(self, msg: TFMessage) -> None:
        """world -> <robot>/odom transforms (safety on): where the neighbours' odom frames are."""
        for tf in msg.transforms:
            r, t = tf.transform.rotation, tf.transform.translation
            if finite(t.x, t.y, r.x, r.y, r.z, r.w):
                self.frames.offer(tf.header.frame_id, tf.child_frame_id,
                                  (float(t.x), float(t.y), yaw_of(r.x, r.y, r.z, r.w)))

    # --- lockstep: a step is computed once all its inputs are here, in step order ---------
    def _lockstep_leader(self, stamp: int, pose: Pose, verdict: str) -> None:
        self._lockstep_offer(stamp, self.inbox.offer_leader, pose)

    def _lockstep_own(self, stamp: int, pose: Pose, verdict: str) -> None:
        self._lockstep_offer(stamp, self.inbox.offer_own, pose)

    def _lockstep_neighbour(self, name: str, stamp: int, pose: Pose) -> None:
        k = ns_to_step(stamp, self.tau_ns)
        self._join_at(k)
        self.inbox.offer_neighbour(name, k, pose)
        self._lockstep_compute()

    def _lockstep_offer(self, stamp: int, offer: Callable[[int, Pose], Any],
                        pose: Pose) -> None:
        k = ns_to_step(stamp, self.tau_ns)
        self._join_at(k)
        again = offer(k, pose)
        if again is not None:
            self.cmd_pub.publish(again)                 # a repeated tick: resend
        self._lockstep_compute()

    def _join_at(self, k: int) -> None:
        """A controller (re)started while the run is at step k > 0 joins there."""
        if self.inbox.join_at(k):
            self.get_logger().info(f'{self.name}: joining the lockstep run at step {k}')

    def _lockstep_compute(self) -> None:
        step = self.inbox.ready()
        while step is not None:
            k, leader, raw = step
            v, omega = self._command(leader, self._own_pose(raw))
            if self.neighbours is not None:
                v, omega = self._filtered(v, omega, raw, *self.neighbours.at_step(k))
            self.inbox.sent(k, self._send(v, omega, k * self.tau_ns))
            step = self.inbox.ready()

    # --- realtime: one command per odometry message, the leader carried to its stamp -------
    def _realtime_leader(self, stamp: int, pose: Pose, verdict: str) -> None:
        if verdict == 'jump':
            self._jumped('leader pose', stamp)
        else:
            self.log.clear('jump_leader pose')
        if self.predictor.offer(pose, stamp, time.monotonic_ns()):
            self._restart_estimator()                    # estimator (7) restarts
            self.log.clear('leader_lost', f'{self.name}: leader pose again, resuming',
                           self.get_logger().info)

    def _realtime_own(self, stamp: int, raw: Pose, verdict: str) -> None:
        own = self._own_pose(raw)
        if verdict == 'jump':
            self._jumped('odometry', stamp)
        else:
            self.log.clear('jump_odometry')
        # the steady clock: a wall-clock step does not make the leader look silent
        if self.predictor.stale(time.monotonic_ns()):
            if self.predictor.pose is not None:
                self.log.start('leader_lost', f'{self.name}: no leader pose for more than '
                               f'{self.leader_timeout} s: commanding zero')
            self._send(0.0, 0.0, stamp)
            return
        leader = self.predictor.at(stamp)
        dt = None
        if self.last_command_stamp is not None:
            # (7) over the interval that really passed, within [tau / 2, 10 tau]
            dt = min(max((stamp - self.last_command_stamp) / NS_PER_S, 0.5 * self.controller.tau),
                     10.0 * self.controller.tau)
        self.last_command_stamp = stamp
        v, omega = self._command(leader, own, dt)
        if self.neighbours is not None:
            v, omega = self._filtered(v, omega, raw, *self.neighbours.newest(stamp))
        self._send(v, omega, stamp)

    def _realtime_neighbour(self, name: str, stamp: int, pose: Pose) -> None:
        assert self.neighbours is not None
        self.neighbours.offer(name, stamp, pose)

    @property
    def leader(self) -> Optional[Pose]:
        """realtime: the newest leader pose taken (None before the first)."""
        return self.predictor.pose

    def _jumped(self, what: str, stamp: int) -> None:
        """realtime: a pose that moved more than the robot can (a restarted robot_sim or
        leader, a relocalisation) restarts the estimator (7); else theta_d_hat would spike by
        the jump of theta_d over tau and break w_max. One log line per episode."""
        self._restart_estimator()
        self.log.start(f'jump_{what}', f'{self.name}: {what} jumped at t = '
                       f'{stamp / NS_PER_S:.3f} s (restarted node?): the estimator restarts')

    def _restart_estimator(self) -> None:
        """Forget theta_d: the next step restarts (7) with theta_d_hat = 0."""
        self.controller.reset()
        self.estimator_restarts += 1

    # --- maths (core) and output -----------------------------------------------------------
    def _command(self, leader: Pose, own: Pose,
                 dt: Optional[float] = None) -> Tuple[float, float]:
        gx, gy = slot_goal(leader[0], leader[1], leader[2], self.slot.radius, self.slot.angle)
        cmd = self.controller.command(gx, gy, own[0], own[1], own[2], dt)
        return cmd.v, cmd.omega

    def _filtered(self, v: float, omega: float, own: Pose, rows: Any,
                  count: int) -> Tuple[float, float]:
        """The command (v [m/s], omega [rad/s]) through the collision-avoidance filter; ``own``
        with the yaw as received (the offline simulator feeds the filter the same)."""
        b, robot = self.barrier, self.scenario.robot
        v, omega, _, _ = self.safety_filter(
            float(v), float(omega), float(own[0]), float(own[1]), float(own[2]), rows, count,
            b.robot_radius, b.lookahead, b.gamma, b.sensing_range, robot.v_max,
            robot.omega_max, self.controller.tau)
        return float(v), float(omega)

    def _send(self, v: float, omega: float, stamp: int) -> Any:
        """Publish the command (v [m/s], omega [rad/s]) answering the odometry of ``stamp``
        [ns]; returns what was published (to resend on a repeated tick)."""
        if self.serialized:
            data = (self.cmd_writer.encode(stamp, v, 0.0, 0.0, 0.0, 0.0, omega)
                    if self.stamped else self.twist_writer.encode(v, 0.0, 0.0, 0.0, 0.0, omega))
            self.cmd_pub.publish(data)
            return data
        if self.stamped:
            msg = TwistStamped()
            msg.header.stamp = time_msg(stamp)
            msg.header.frame_id = f'{self.name}/base_link'
            twist = msg.twist
        else:
            msg = Twist()
            twist = msg
        twist.linear.x = v
        twist.angular.z = omega
        self.cmd_pub.publish(msg)
        return msg


def main(args: Optional[List[str]] = None) -> None:
    run(FollowerController, args)


if __name__ == '__main__':
    main()
