"""A robot's ``cmd_vel`` as a controller publishes it: geometry_msgs/TwistStamped (the header
stamp is that of the odometry the command answers, the frame the robot's body) or Twist, packed
as CDR bytes here (:mod:`formation_control.nodes.plumbing.cdr_readers`) or built as rclpy message
objects (the same content)."""
from __future__ import annotations

from typing import Any

from geometry_msgs.msg import Twist, TwistStamped
from rclpy.node import Node
from rclpy.qos import QoSProfile

from formation_control.nodes.plumbing.cdr_writers import TwistStampedWriter, TwistWriter
from formation_control.nodes.plumbing.messages import time_msg


class CommandOutput:
    """``topic`` of ``node``: stamped (frame ``frame``) or not, serialized or not."""

    def __init__(self, node: Node, topic: str, frame: str, stamped: bool, serialized: bool,
                 qos: QoSProfile) -> None:
        self.frame = frame
        self.stamped, self.serialized = stamped, serialized
        self.stamped_writer = TwistStampedWriter(frame)
        self.twist_writer = TwistWriter()
        self.publisher = node.create_publisher(TwistStamped if stamped else Twist, topic, qos)

    @staticmethod
    def writer(stamped: bool, frame: str) -> Any:
        """The CDR writer of the command: TwistStamped in ``frame``, or Twist."""
        return TwistStampedWriter(frame) if stamped else TwistWriter()

    def send(self, v: float, omega: float, stamp: int) -> Any:
        """Publish the command (v [m/s], omega [rad/s]) answering the odometry of ``stamp``
        [ns]; returns what was published (to resend on a repeated tick)."""
        if self.serialized:
            data = (self.stamped_writer.encode(stamp, v, 0.0, 0.0, 0.0, 0.0, omega)
                    if self.stamped else self.twist_writer.encode(v, 0.0, 0.0, 0.0, 0.0, omega))
            self.publisher.publish(data)
            return data
        msg: Any
        if self.stamped:
            msg = TwistStamped()
            msg.header.stamp = time_msg(stamp)
            msg.header.frame_id = self.frame
            twist = msg.twist
        else:
            msg = Twist()
            twist = msg
        twist.linear.x = v
        twist.angular.z = omega
        self.publisher.publish(msg)
        return msg

    def resend(self, published: Any) -> None:
        """Publish again what :meth:`send` returned."""
        self.publisher.publish(published)
