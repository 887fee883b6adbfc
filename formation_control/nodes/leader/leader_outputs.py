"""What ``virtual_leader`` publishes: its pose (/formation/leader_pose), odometry
(/formation/leader/odom) and the TF <world_frame> -> leader/base_link at every step, its command
(/formation/leader/cmd_vel, for the checker), and once the reference path
(/formation/reference_path, transient local). As CDR bytes packed here, or with
``serialized_publish:=false`` as message objects of the same content."""
from __future__ import annotations

from typing import List, NamedTuple, Optional, Tuple

import numpy as np
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry, Path
from rclpy.node import Node
from rclpy.qos import QoSProfile
from tf2_msgs.msg import TFMessage

from formation_control.core.control.kinematics import DiffDriveState
from formation_control.core.inputs.stamps import NS_PER_S, yaw_quaternion
from formation_control.core.reference.goals import GoalPath
from formation_control.core.reference.path import Trajectory
from formation_control.nodes.plumbing.cdr_writers import (OdometryWriter, PathWriter,
                                                          PoseStampedWriter, TransformWriter)
from formation_control.nodes.plumbing.command_output import CommandOutput
from formation_control.core.topics import (LEADER_CMD_TOPIC, LEADER_ODOM_TOPIC, LEADER_POSE_TOPIC,
                                           REFERENCE_PATH_TOPIC, WORLD_FRAME)
from formation_control.nodes.plumbing.messages import time_msg, yaw_to_quaternion
from formation_control.nodes.plumbing.qos import LATCHED_QOS
from formation_control.nodes.plumbing.visuals import TF_QOS, tf_message, transform
from formation_control.core.topics import TF_TOPIC

#: The leader's body frame (REP-105 with the formation's prefix).
LEADER_FRAME = 'leader/base_link'


class ReferencePath(NamedTuple):
    """A reference path's poses (x [m], y [m], qz, qw) and, for a plan through goals, each
    pose's time on it [ns] (its stamp is that after the plan's start); None: the poses are
    not stamped."""

    poses: List[Tuple[float, float, float, float]]
    offsets: Optional[List[int]]


class LeaderOutputs:
    """The leader's publishers on ``node``: the state topics offered with ``offered``."""

    def __init__(self, node: Node, state: DiffDriveState, offered: QoSProfile,
                 serialized: bool, world: str = WORLD_FRAME) -> None:
        self.state = state
        self.world = world                          # the formation's fixed frame
        self.serialized = serialized
        self.pose_pub = node.create_publisher(PoseStamped, LEADER_POSE_TOPIC, offered)
        self.odom_pub = node.create_publisher(Odometry, LEADER_ODOM_TOPIC, offered)
        self.command = CommandOutput(node, LEADER_CMD_TOPIC, LEADER_FRAME, True, serialized,
                                     offered)
        self.path_pub = node.create_publisher(Path, REFERENCE_PATH_TOPIC, LATCHED_QOS)
        self.tf_pub = node.create_publisher(TFMessage, TF_TOPIC, TF_QOS)   # world -> leader
        self.pose_writer = PoseStampedWriter(world)
        self.odom_writer = OdometryWriter(world, LEADER_FRAME)
        self.tf_writer = TransformWriter(world, LEADER_FRAME)
        self.path_writer = PathWriter(world)

    def path(self, trajectory: Trajectory, points: int, start_ns: int,
             plan_ns: Optional[int] = None) -> None:
        """The reference path, ``points`` poses over one period, stamped with the leader's
        t = 0 (what ``analyze`` aligns x_d(t) with; transient local, so a late recorder still
        gets it); the poses of a plan through goals stamped with when x_d is there, from
        ``plan_ns`` (when it was made; default ``start_ns``)."""
        self.publish_path(self.path_message(trajectory, points), start_ns, plan_ns)

    def path_message(self, trajectory: Trajectory, points: int) -> ReferencePath:
        """The reference path of :meth:`path`, its poses computed and not yet stamped. As a
        message object, 400 poses took about 10 ms of Python, a whole tau, and held the
        realtime leader's first pose back 20-110 ms at t = 0 (the followers started that
        much behind the offline run): the realtime leader computes its first path before
        t = 0, and it is sent as CDR bytes."""
        t = np.linspace(0.0, trajectory.period, points)
        xs, ys = trajectory.position(t)
        headings = trajectory.heading(t)
        poses = [(float(x), float(y), *yaw_quaternion(float(yaw)))
                 for x, y, yaw in zip(xs, ys, headings)]
        # a plan through goals: each pose stamped with when x_d is there (analyze aligns a
        # replanned reference by them)
        offsets = ([int(round(float(ti) * NS_PER_S)) for ti in t]
                   if isinstance(trajectory, GoalPath) else None)
        return ReferencePath(poses, offsets)

    def publish_path(self, reference: ReferencePath, start_ns: int,
                     plan_ns: Optional[int] = None) -> None:
        """Stamp ``reference`` (see :meth:`path`) and publish it."""
        origin = start_ns if plan_ns is None else plan_ns
        stamps = ([origin + offset for offset in reference.offsets]
                  if reference.offsets is not None else [0] * len(reference.poses))
        if self.serialized:
            self.path_pub.publish(self.path_writer.encode(start_ns, [
                (ns, x, y, qz, qw) for ns, (x, y, qz, qw) in zip(stamps, reference.poses)]))
            return
        path = Path()
        path.header.frame_id = self.world
        path.header.stamp = time_msg(start_ns)
        for ns, (x, y, qz, qw) in zip(stamps, reference.poses):
            pose = PoseStamped()
            pose.header.frame_id = self.world
            pose.header.stamp = time_msg(ns)
            pose.pose.position.x, pose.pose.position.y = x, y
            pose.pose.orientation.z, pose.pose.orientation.w = qz, qw
            path.poses.append(pose)
        self.path_pub.publish(path)

    def publish(self, stamp: int) -> None:
        """The state stamped ``stamp`` [ns]: pose, odometry (the twist applied over the last
        step), TF."""
        s = self.state
        if self.serialized:
            qz, qw = yaw_quaternion(s.theta)
            self.pose_pub.publish(self.pose_writer.encode(stamp, s.x, s.y, 0.0, 0.0, 0.0,
                                                          qz, qw))
            self.odom_pub.publish(self.odom_writer.encode(stamp, s.x, s.y, 0.0, 0.0, 0.0,
                                                          qz, qw, s.v, 0.0, 0.0, 0.0, 0.0,
                                                          s.omega))
            self.tf_pub.publish(self.tf_writer.encode(stamp, s.x, s.y, 0.0, 0.0, 0.0, qz, qw))
            return
        stamp_msg = time_msg(stamp)
        pose = PoseStamped()
        pose.header.stamp = stamp_msg
        pose.header.frame_id = self.world
        pose.pose.position.x = s.x
        pose.pose.position.y = s.y
        pose.pose.orientation = yaw_to_quaternion(s.theta)
        self.pose_pub.publish(pose)
        odom = Odometry()
        odom.header = pose.header
        odom.child_frame_id = LEADER_FRAME
        odom.pose.pose = pose.pose
        odom.twist.twist.linear.x = s.v
        odom.twist.twist.angular.z = s.omega
        self.odom_pub.publish(odom)
        self.tf_pub.publish(tf_message([transform(self.world, LEADER_FRAME, stamp_msg, s.x,
                                                  s.y, s.theta)]))
