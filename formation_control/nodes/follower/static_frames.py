"""Where a follower's odometry is in the formation's world frame (REP-105): its own odom frame
sits at ``odom_origin`` and is announced on /tf_static (world -> the frame its odometry names;
``<robot>/odom`` until it names one: a robot the formation did not start), and with collision
avoidance the other followers' odom frames are read from /tf_static as their controllers
announce them, so a neighbour is seen where it is."""
from __future__ import annotations


from rclpy.node import Node
from tf2_msgs.msg import TFMessage

from formation_control.core.pose import Pose
from formation_control.core.inputs.frames import IDENTITY, odom_to_world, OdomFrames
from formation_control.core.inputs.stamps import yaw_of
from formation_control.core.topics import WORLD_FRAME
from formation_control.nodes.plumbing.messages import finite
from formation_control.nodes.plumbing.visuals import (TF_STATIC_LISTEN_QOS, TF_STATIC_QOS,
                                                      tf_message, transform)
from formation_control.core.topics import TF_STATIC_TOPIC


class FollowerFrames:
    """The odom frames of follower ``name`` on ``node`` (its own at ``origin``: x [m], y [m],
    yaw [rad] in the frame ``world``); ``announcing`` False (pose_source tf: the robot's own TF
    tree places its odom frame) announces nothing."""

    def __init__(self, node: Node, name: str, origin: Pose, world: str = WORLD_FRAME,
                 announcing: bool = True) -> None:
        self.node = node
        self.origin = origin
        self.world = world
        self.announcing = announcing
        self.publisher = node.create_publisher(TFMessage, TF_STATIC_TOPIC, TF_STATIC_QOS)
        self.frame = ''
        self.named = False                       # the odometry named its own frame
        self.announce(f'{name}/odom')
        self.others = OdomFrames(world)

    def announce(self, frame: str) -> None:
        """/tf_static world -> ``frame`` (the robot's odom frame) at ``origin``."""
        if not frame or frame == self.frame or not self.announcing:
            return
        self.frame = frame
        x, y, yaw = self.origin
        self.publisher.publish(tf_message([transform(
            self.world, frame, self.node.get_clock().now().to_msg(), x, y, yaw)]))

    def odometry_frame(self, frame: str) -> None:
        """The frame the robot's first odometry message names: announced in place of
        ``<robot>/odom``."""
        if not self.named:
            self.named = True
            self.announce(frame)

    def own_to_world(self, x: float, y: float, yaw: float) -> Pose:
        """The own odometry (in the robot's odom frame, at ``origin``) in the world."""
        if self.origin == IDENTITY:
            return x, y, yaw
        return odom_to_world(self.origin, x, y, yaw)

    def listen(self) -> None:
        """Collision avoidance: follow the other followers' odom frames on /tf_static."""
        self.node.create_subscription(TFMessage, TF_STATIC_TOPIC, self._on_tf_static,
                                      TF_STATIC_LISTEN_QOS)

    def _on_tf_static(self, msg: TFMessage) -> None:
        for tf in msg.transforms:
            r, t = tf.transform.rotation, tf.transform.translation
            if finite(t.x, t.y, r.x, r.y, r.z, r.w):
                self.others.offer(tf.header.frame_id, tf.child_frame_id,
                                  (float(t.x), float(t.y), yaw_of(r.x, r.y, r.z, r.w)))
