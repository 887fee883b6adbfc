"""leader_relay: a robot as the formation's leader.

Publishes the pose of a real robot (teleoperated, or driven by its own planner) in the
formation's ``world_frame`` on /formation/leader_pose, with the stamp it carries, and as
odometry on /formation/leader/odom: the followers and the checker work as with the virtual
leader. The pose comes from

- ``source``: the robot's odometry topic (nav_msgs/Odometry), its frame placed at
  ``odom_origin`` in the world frame; the odometry's twist is relayed with it; or
- ``source_frame``: the robot's body frame, looked up in the world frame on /tf and /tf_static
  (formation_control.core.inputs.tf_buffer), at the stamp of each new transform of the body
  (the rest of the chain, e.g. a localisation's map -> odom, within ``transform_timeout``).

Every input is checked as the followers check theirs (finite fields, a unit quaternion, a
stamp of this run, newer than the last one); a refused one is counted and logged once per
episode. The config should say ``trajectory.type: external`` with the envelope the formation
was checked for (``max_speed``, ``min_turn_radius``): the checker watches the leader against it.
"""
from __future__ import annotations

import math
from typing import Any, Dict, List, Optional, Tuple

from nav_msgs.msg import Odometry
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from rclpy.serialization import deserialize_message

from formation_control.core.inputs.frames import check_origin, odom_to_world
from formation_control.core.inputs.received import pose_problem, stamp_problem
from formation_control.core.inputs.stamps import NS_PER_S, yaw_of, yaw_quaternion
from formation_control.core.inputs.tf_buffer import frame_name, TransformUnavailable
from formation_control.core.config.errors import ParameterError
from formation_control.core.pose import Pose
from formation_control.core.time_mode import REALTIME
from formation_control.nodes.leader.leader_outputs import LEADER_FRAME
from formation_control.core.options.relay_options import RelayOptions
from formation_control.nodes.plumbing.cdr_readers import NotAMessage, odometry_pose
from formation_control.nodes.plumbing.cdr_writers import OdometryWriter, PoseStampedWriter
from formation_control.nodes.plumbing.declared_options import (scenario_and_options, scenario_of,
                                                               StartupError)
from formation_control.core.topics import LEADER_ODOM_TOPIC, LEADER_POSE_TOPIC
from formation_control.nodes.plumbing.logs import OnceLogger
from formation_control.nodes.plumbing.qos import qos_monitoring, STATE_QOS, with_monitoring
from formation_control.nodes.plumbing.runtime import run
from formation_control.nodes.transforms.tf_listener import TfListener


class LeaderRelay(Node):
    """Relays a robot's pose as the formation's leader pose."""

    OPTIONS = RelayOptions

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('leader_relay', **kwargs)
        self.options = scenario_and_options(self, self.OPTIONS)
        now = self.options.now
        self.scenario = scenario_of(self)
        if bool(now.source) == bool(now.source_frame):
            raise StartupError('give exactly one of source (an odometry topic, e.g. '
                               '-p source:=/tb0/odom) and source_frame (a TF frame, e.g. '
                               '-p source_frame:=tb0/base_footprint)')
        try:
            self.origin = check_origin('odom_origin', now.odom_origin)
        except ParameterError as exc:
            raise StartupError(str(exc)) from exc
        self.world = now.world_frame
        self.log = OnceLogger(self.get_logger().warning)
        self.refused = 0                               # inputs not relayed
        self.relayed = 0
        self.last_stamp = -1
        self.last_pose: Optional[Tuple[int, Pose]] = None       # for a TF source's twist
        offered = with_monitoring(STATE_QOS, *qos_monitoring(
            now.qos_deadline, now.qos_liveliness_lease, REALTIME))
        self.pose_pub = self.create_publisher(PoseStamped, LEADER_POSE_TOPIC, offered)
        self.odom_pub = self.create_publisher(Odometry, LEADER_ODOM_TOPIC, offered)
        self.pose_writer = PoseStampedWriter(self.world)
        self.odom_writer = OdometryWriter(self.world, LEADER_FRAME)
        if now.source:
            self.create_subscription(Odometry, now.source, self._on_odometry, STATE_QOS,
                                     raw=True)
            what = f'odometry {self.resolve_topic_name(now.source)} (its frame at ' \
                   f'{list(self.origin)} in {self.world})'
        else:
            self.body = frame_name(now.source_frame)
            self.tf = TfListener(self, self.world, now.transform_timeout, self._on_transforms)
            what = f'frame {self.body} in {self.world} from /tf and /tf_static'
        envelope = self.scenario.trajectory
        self.get_logger().info(
            f'relaying {what} as the leader on {LEADER_POSE_TOPIC}' + (
                f' (envelope: {envelope.max_speed:g} m/s, turns >= {envelope.min_turn_radius:g}'
                ' m)' if envelope.external else
                f'; the config has trajectory.type {envelope.type}, not external: the checker '
                'has no envelope to watch the leader against'))

    # --- source: an odometry topic ---------------------------------------------------------
    def _on_odometry(self, data: bytes) -> None:
        try:
            stamp, x, y, qx, qy, qz, qw = odometry_pose(data)
        except NotAMessage:
            self._refuse('not a nav_msgs/Odometry')
            return
        problem = stamp_problem(stamp) or pose_problem(x, y, qx, qy, qz, qw)
        if problem is not None:
            self._refuse(problem)
            return
        pose = odom_to_world(self.origin, float(x), float(y), yaw_of(qx, qy, qz, qw))
        twist = deserialize_message(data, Odometry).twist.twist    # readable: the pose was
        speeds = (float(twist.linear.x), float(twist.linear.y), float(twist.angular.z))
        self._relay(stamp, pose, speeds if all(math.isfinite(v) for v in speeds) else
                    (0.0, 0.0, 0.0))

    # --- source_frame: the TF tree ----------------------------------------------------------
    def _on_transforms(self, taken: List[Tuple[str, int]]) -> None:
        """New dynamic transforms: the body's pose at the stamp of each on its chain."""
        chain = self.tf.chain(self.body)
        for stamp in sorted({stamp for child, stamp in taken if child in chain}):
            try:
                pose = self.tf.pose(self.body, stamp)
            except TransformUnavailable as exc:
                self._refuse(f'no pose of {self.body} in {self.world}: {exc}')
                continue
            self._relay(stamp, pose, self._twist(stamp, pose))

    def _twist(self, stamp: int, pose: Pose) -> Tuple[float, float, float]:
        """(v_x, v_y [m/s] in the body frame, omega [rad/s]) from the last relayed pose."""
        last, self.last_pose = self.last_pose, (stamp, pose)
        if last is None or stamp <= last[0]:
            return 0.0, 0.0, 0.0
        dt = (stamp - last[0]) / NS_PER_S
        dx, dy = pose[0] - last[1][0], pose[1] - last[1][1]
        c, s = math.cos(pose[2]), math.sin(pose[2])
        return ((c * dx + s * dy) / dt, (-s * dx + c * dy) / dt,
                math.remainder(pose[2] - last[1][2], 2.0 * math.pi) / dt)

    # --- out -------------------------------------------------------------------------------
    def _refuse(self, why: str) -> None:
        self.refused += 1
        self.log.start('refused', f'leader_relay: not relayed: {why}')

    def _relay(self, stamp: int, pose: Pose, twist: Tuple[float, float, float]) -> None:
        """Publish the leader at ``stamp`` [ns]: pose and odometry in the world frame."""
        if stamp <= self.last_stamp:
            self._refuse(f'stamp {stamp / NS_PER_S:.9f} s not newer than the last relayed one')
            return
        self.log.clear('refused', 'leader_relay: relaying again', self.get_logger().info)
        self.last_stamp = stamp
        x, y, yaw = pose
        qz, qw = yaw_quaternion(yaw)
        self.pose_pub.publish(self.pose_writer.encode(stamp, x, y, 0.0, 0.0, 0.0, qz, qw))
        self.odom_pub.publish(self.odom_writer.encode(stamp, x, y, 0.0, 0.0, 0.0, qz, qw,
                                                      twist[0], twist[1], 0.0, 0.0, 0.0,
                                                      twist[2]))
        self.relayed += 1

    def summary(self) -> Dict[str, int]:
        """How many poses were relayed and how many inputs refused."""
        return {'relayed': self.relayed, 'refused': self.refused}

    def finish(self) -> int:
        """The closing line."""
        self.get_logger().info(f'leader_relay: {self.relayed} poses relayed, {self.refused} '
                               'inputs refused')
        return 0


def main(args: Optional[List[str]] = None) -> None:
    run(LeaderRelay, args, exit_code=lambda node: node.finish())


if __name__ == '__main__':
    main()
