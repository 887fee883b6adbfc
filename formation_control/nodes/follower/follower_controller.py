"""follower_controller: the controller (40), (41) of one follower on its slot (35), (36).

Subscribes to /formation/leader_pose and its own ``odom``; publishes ``cmd_vel``. The slot comes
from the formation (by follower name) and can be changed at run time with the parameters
``slot_radius`` + ``slot_angle`` or ``slot_offset`` [x, y] (validated; a refused value leaves the
old slot in force). The time mode gives the schedule, chosen once (nodes.follower.strategies),
which returns the commands the node publishes; the command itself is the follower's law
(core.control.follower_law). realtime: one command per odom message, with the newest leader
pose; a leader
silent for longer than ``leader_timeout`` makes the follower command zero, and the estimator (7)
restarts when it returns. lockstep: the command for t_k is computed once both the leader pose
and the odom stamped t_k are here, steps strictly in order. Every received pose goes through
one input check (formation_control.nodes.follower.pose_checks).

With ``safety.enabled`` the command goes through the collision-avoidance filter
(formation_control.core.control.safety) against the other followers' poses, read from their
``/<follower>/odom``: in lockstep those stamped t_k (the step waits for them), in realtime the
newest ones, each taken as having moved as fast as it can since.
"""
from __future__ import annotations

from functools import partial
from typing import Any, List, Optional, Union
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.parameter import Parameter

from formation_control.core.pose import Pose
from formation_control.core.time_mode import time_mode
from formation_control.core.control.controller import theta_d_rate_bound, TrackingController
from formation_control.core.control.follower_law import FollowerLaw
from formation_control.core.config.errors import ParameterError
from formation_control.core.config.scenario import Slot
from formation_control.core.control.slots import changed_slot, SLOT_OPTIONS
from formation_control.core.inputs.frames import check_origin
from formation_control.core.inputs.tf_buffer import robot_frame
from formation_control.core.control.leader_predictor import LeaderPredictor
from formation_control.core.control.neighbours import NeighbourPoses
from formation_control.core.options.follower_options import FollowerOptions
from formation_control.core.config.scenario import lookahead_speed
from formation_control.core.inputs.stamps import NS_PER_S
from formation_control.nodes.plumbing.cdr_readers import (child_frame_id, frame_id, NotAMessage,
                                                          odometry_pose, pose_stamped)
from formation_control.nodes.plumbing.command_output import CommandOutput
from formation_control.nodes.follower.static_frames import FollowerFrames
from formation_control.nodes.follower.compiled_inputs import CompiledInputs
from formation_control.nodes.follower.pose_checks import neighbour_key, PoseInputs
from formation_control.nodes.follower.strategies import (Commands, LockstepSchedule,
                                                         RealtimeSchedule)
from formation_control.nodes.transforms.tf_listener import TfListener
from formation_control.core.topics import LEADER_POSE_TOPIC
from formation_control.nodes.plumbing.logs import OnceLogger
from formation_control.nodes.plumbing.declared_options import (scenario_and_options, scenario_of,
                                                               StartupError)
from formation_control.nodes.plumbing.qos import (control_qos, qos_monitoring, STATE_QOS,
                                                  with_monitoring)
from formation_control.nodes.plumbing.runtime import run


def _as_given(x: float, y: float, yaw: float) -> Pose:
    """A pose already in the world frame (the leader's)."""
    return x, y, yaw


class FollowerController(Node):
    """Controller of follower /<name>."""

    OPTIONS = FollowerOptions

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('follower_controller', **kwargs)
        start_slot = self._read_options()
        robot, ctrl = self.scenario.robot, self.scenario.controller
        self.log = OnceLogger(self.get_logger().warning)
        # one pose stream per input, whoever else publishes on the topic
        self.inputs = PoseInputs(self.name, robot.v_max, robot.omega_max, self.log, self.info)
        self.refused = self.inputs.refused             # messages not used, per input
        if not self.mode.stepped:
            self.inputs.unplaced_own = 'commanding zero until the chain is whole again'
        odom_topic = self.resolve_topic_name('odom')
        self.inputs.add('leader', 'leader', 'leader pose',
                        partial(self.count_publishers, LEADER_POSE_TOPIC))
        self.inputs.add('own', 'own', 'odometry', partial(self.count_publishers, odom_topic))
        others = [other for other in self.scenario.follower_names if other != self.name]
        self._collision_avoidance(others)
        #: the command of this follower from its inputs (its heading, the estimator (7))
        self.law = FollowerLaw(self._tracking_controller(), start_slot, robot,
                               self.barrier, self.neighbours)
        leader_timeout = self.options.now.leader_timeout
        # the time mode's schedule, chosen here once: which inputs make a command, and when
        self.schedule: Union[LockstepSchedule, RealtimeSchedule] = (
            LockstepSchedule(self.law, self.name, int(round(ctrl.sample_time * NS_PER_S)),
                             self.info)
            if self.mode.stepped else
            RealtimeSchedule(self.law, self.name,
                             LeaderPredictor(robot.v_max, robot.omega_max, ctrl.sample_time,
                                             leader_timeout),
                             ctrl.sample_time, leader_timeout, self.log, self.info))
        # compiled (or loaded from numba's cache) before any subscription
        self.compiled = CompiledInputs(self)
        self._connect(others)
        self.options.on_change = self._slot_changed
        self.get_logger().info(f'{self.name}: slot R = {self.slot.radius:g} m, alpha = '
                               f'{self.slot.angle:.4f} rad, {self.mode}')

    def _read_options(self) -> Slot:
        """The options and the scenario; returns this follower's slot at start-up (StartupError
        when refused)."""
        default_name = self.get_namespace().strip('/').split('/')[-1]
        self.options = scenario_and_options(self, self.OPTIONS, {'robot_name': default_name})
        self.mode = time_mode(self.options.now.time_mode)
        self.name = self.options.now.robot_name
        alias = self.options.now.enable_stamped_cmd_vel
        self.stamped = self.options.now.cmd_vel_stamped if alias is None else alias
        try:
            self.odom_origin = check_origin('odom_origin', self.options.now.odom_origin)
        except ParameterError as exc:
            raise StartupError(str(exc)) from exc
        self.world = self.options.now.world_frame
        self.from_tf = self.options.now.pose_source == 'tf'
        self.base_frame = robot_frame(self.options.now.base_frame, self.name, own=self.name)
        self.scenario = scenario_of(self)
        followers = self.scenario.follower_names
        if self.name not in followers:
            raise StartupError(f'robot_name = {self.name!r}: not in formation.followers '
                               f'{list(followers)} (run in namespace /<follower>)')
        assert self.scenario.formation is not None          # it has followers
        slot = self.scenario.formation.slots[followers.index(self.name)]
        # a slot given at start-up
        slot = changed_slot(slot, self._slot_options(list(SLOT_OPTIONS))) or slot
        # the slot in force, as `ros2 param get` shows it
        self.set_parameters([Parameter('slot_radius', value=slot.radius),
                             Parameter('slot_angle', value=slot.angle)])
        return slot

    def _tracking_controller(self) -> TrackingController:
        """The controller (11), (12) with the estimator (7), rate-limited as the mode says."""
        robot, ctrl = self.scenario.robot, self.scenario.controller
        limited = self.mode.rate_limited(self.options.now.theta_d_rate_limit,
                                         ctrl.theta_d_rate_limit)
        return TrackingController(robot.v_max, robot.omega_max, ctrl.eta_v, ctrl.eta_omega,
                                  ctrl.omega_margin, ctrl.sample_time,
                                  rate_limit=theta_d_rate_bound(limited, ctrl.omega_margin))

    def _collision_avoidance(self, others: List[str]) -> None:
        """With ``safety.enabled``: the neighbours' poses (the law compiles the filter)."""
        robot, ctrl = self.scenario.robot, self.scenario.controller
        self.barrier = self.scenario.barrier
        self.neighbours = NeighbourPoses(
            others, lookahead_speed(robot.v_max, robot.omega_max, self.barrier.lookahead),
            max(self.options.now.leader_timeout, 10.0 * ctrl.sample_time)
        ) if self.barrier.enabled else None

    def _connect(self, others: List[str]) -> None:
        """The command output, the odom frames and every subscription."""
        offered = with_monitoring(STATE_QOS, *qos_monitoring(
            self.options.now.qos_deadline, self.options.now.qos_liveliness_lease, self.mode))
        self.output = CommandOutput(self, 'cmd_vel', f'{self.name}/base_link', self.stamped,
                                    self.options.now.serialized_publish, offered)
        self.cmd_pub = self.output.publisher
        self.frames = FollowerFrames(self, self.name, self.odom_origin, self.world,
                                     announcing=not self.from_tf)
        self.tf_poses = (TfListener(self, self.world, self.options.now.transform_timeout)
                         if self.from_tf else None)
        if self.from_tf:
            self.get_logger().info(
                f'{self.name}: pose of {self.base_frame} in {self.world} from /tf and '
                f'/tf_static at each odometry stamp (transform_timeout '
                f'{self.options.now.transform_timeout:g} s)'
                + ('; odom_origin is not used' if self.odom_origin != (0.0, 0.0, 0.0) else ''))
        # raw: the poses are read from the CDR bytes
        # (formation_control.nodes.plumbing.cdr_readers), 40x cheaper
        # in one process of several followers, the first one's takes it for all of them
        # (formation_control.nodes.one_process.shared_subscriptions)
        self.leader_subscription = self.create_subscription(
            PoseStamped, LEADER_POSE_TOPIC, self.on_leader_pose, control_qos(self.mode),
            raw=True)
        self.create_subscription(Odometry, 'odom', self._on_odom, control_qos(self.mode),
                                 raw=True)
        if self.neighbours is not None:
            self._subscribe_neighbours(others)

    def _subscribe_neighbours(self, others: List[str]) -> None:
        """Collision avoidance: the other followers' odometry, and where their odom frames are
        in the world frame as their controllers announce them (odom_origin -> /tf_static): a
        robot the formation did not start is seen where it is (pose_source tf: the neighbours'
        body frames in the TF tree)."""
        if not self.from_tf:
            self.frames.listen()
        for other in others:
            topic = f'/{other}/odom'
            self.inputs.add(neighbour_key(other), 'neighbours', f'odometry of neighbour {other}',
                            partial(self.count_publishers, topic))
            self.create_subscription(Odometry, topic, partial(self._on_neighbour, other),
                                     control_qos(self.mode), raw=True)
        b = self.barrier
        self.get_logger().info(
            f'{self.name}: collision avoidance on (r = {b.robot_radius:g} m, l = '
            f'{b.lookahead:g} m, gamma = {b.gamma:g} 1/s, range {b.sensing_range:g} m) '
            f'against {", ".join(others) or "nobody"}')

    # --- run-time slot changes -------------------------------------------------------------
    def _slot_options(self, names: List[str]) -> List[Any]:
        """(name, value) of the slot options among ``names`` that have a value."""
        return [(name, self.options.values[name]) for name in names
                if name in SLOT_OPTIONS and self.options.values[name] is not None]

    def _slot_changed(self, names: List[str]) -> None:
        """The slot after a change of ``slot_radius``, ``slot_angle`` or ``slot_offset`` among
        ``names`` (already checked: a refused value never gets here and the old slot stays)."""
        new_slot = changed_slot(self.slot, self._slot_options(names))
        if new_slot is not None and new_slot != self.slot:
            self.law.slot = new_slot
            self.get_logger().info(f'{self.name}: slot R = {new_slot.radius:g} m, alpha = '
                                   f'{new_slot.angle:.4f} rad')

    @property
    def slot(self) -> Slot:
        """The slot in force (35): R [m], alpha [rad]."""
        return self.law.slot

    @property
    def controller(self) -> TrackingController:
        """The controller (11), (12) with the estimator (7) memory."""
        return self.law.controller

    @property
    def heading(self) -> Optional[float]:
        """The continuous heading made from the odometry yaws [rad] (None before the first)."""
        return self.law.heading

    @property
    def estimator_restarts(self) -> int:
        """How often the estimator (7) restarted (a leader back, a pose jump, a lost pose)."""
        return self.law.estimator_restarts

    # --- inputs: each gives the schedule a checked pose and publishes what it returns --------
    def on_leader_pose(self, data: bytes) -> None:
        """The leader pose as CDR bytes (read by formation_control.nodes.plumbing.cdr_readers),
        from this node's subscription or the one its process shares."""
        plain = self.compiled.plain_pose('leader', data, False)
        if plain is not None:
            self._publish(self.schedule.take_leader(*plain))
            return
        try:
            received = pose_stamped(data)
        except NotAMessage:
            self.refused['leader'] += 1
            return
        checked = self.inputs.checked('leader', received, _as_given)
        if checked is not None:
            self._publish(self.schedule.take_leader(received.stamp, checked))

    def _on_odom(self, data: bytes) -> None:
        if self.compiled.odometry is not None and self.compiled.plain_odometry(data):
            return
        if self.compiled.own and self.frames.named:
            plain = self.compiled.plain_pose('own', data, True)
            if plain is not None:
                self._publish(self.schedule.take_own(*plain))
                return
        try:
            received = odometry_pose(data)
        except NotAMessage:
            self.refused['own'] += 1
            return
        odom_frame = frame_id(data)
        if self.tf_poses is None:
            self.frames.odometry_frame(odom_frame)     # the robot's own name for its frame
            to_world = self.frames.own_to_world
        else:
            to_world = partial(self.tf_poses.pose_of, self.base_frame, odom_frame,
                               child_frame_id(data), received.stamp)
        checked = self.inputs.checked('own', received, to_world)
        if checked is not None:
            self._publish(self.schedule.take_own(received.stamp, checked))
        elif self.inputs.unplaced:
            self._publish(self.schedule.pose_unknown(received.stamp))

    def _on_neighbour(self, name: str, data: bytes) -> None:
        """Another follower's odometry (safety on): a pose the filter keeps clear of."""
        try:
            received = odometry_pose(data)
        except NotAMessage:
            self.refused['neighbours'] += 1
            return
        to_world = (partial(self.frames.others.to_world, frame_id(data))
                    if self.tf_poses is None else
                    partial(self.tf_poses.pose_of,
                            robot_frame(self.base_frame, name, own=self.name),
                            frame_id(data), child_frame_id(data), received.stamp))
        checked = self.inputs.checked(neighbour_key(name), received, to_world)
        if checked is not None:
            self._publish(self.schedule.take_neighbour(name, received.stamp, checked.pose))

    def _publish(self, commands: Commands) -> None:
        """Publish the commands a schedule returned, in order."""
        for command in commands:
            if command.data is not None:           # written by a compiled path
                self.cmd_pub.publish(command.data)
            else:
                self.output.send(command.v, command.omega, command.stamp)

    @property
    def leader(self) -> Optional[Pose]:
        """realtime: the newest leader pose taken (None before the first)."""
        return self.schedule.leader

    def info(self, line: str) -> None:
        """An info line on the node's logger."""
        self.get_logger().info(line)


def main(args: Optional[List[str]] = None) -> None:
    run(FollowerController, args)


if __name__ == '__main__':
    main()
