#!/usr/bin/env python3
"""What one published message costs: rclpy message objects against CDR bytes packed here.

    python benchmarks/publish_cost.py [--count N]

For each message type on the per-step paths (Odometry, TwistStamped, TFMessage with one
transform, JointState, PoseStamped) prints the cost of filling the message object and
``publish(msg)`` (the earlier path, ``serialized_publish:=false``) and of packing the same
content with :mod:`formation_control.nodes.plumbing.cdr_readers` and ``publish(bytes)`` (the
default), in microseconds per message, and the ratio. One raw subscription in the same process
matches each publisher (so the middleware really delivers); it is not spun, so only the publish
side counts.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path
from typing import Any, Callable, Dict, Tuple

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import rclpy  # noqa: E402
from geometry_msgs.msg import PoseStamped, TwistStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.qos import QoSProfile  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from tf2_msgs.msg import TFMessage  # noqa: E402

from formation_control.nodes.plumbing import cdr_writers as cdr  # noqa: E402
from formation_control.nodes.plumbing.messages import time_msg  # noqa: E402
from formation_control.nodes.plumbing.visuals import tf_message, transform  # noqa: E402


def _cases() -> Dict[str, Tuple[Any, Callable[[int], Any], Callable[[int], bytes]]]:
    odom = Odometry()
    odom.header.frame_id, odom.child_frame_id = 'robot1/odom', 'robot1/base_link'
    odom_writer = cdr.OdometryWriter('robot1/odom', 'robot1/base_link')

    def odom_msg(k: int) -> Any:
        odom.header.stamp = time_msg(k * 10_000_000)
        odom.pose.pose.position.x = 0.001 * k
        odom.pose.pose.position.y = 0.002 * k
        odom.pose.pose.orientation.z = math.sin(0.0005 * k)
        odom.pose.pose.orientation.w = math.cos(0.0005 * k)
        odom.twist.twist.linear.x = 0.1
        odom.twist.twist.angular.z = 0.2
        return odom

    def odom_bytes(k: int) -> bytes:
        return odom_writer.encode(k * 10_000_000, 0.001 * k, 0.002 * k, 0.0, 0.0, 0.0,
                                  math.sin(0.0005 * k), math.cos(0.0005 * k), 0.1, 0.0, 0.0,
                                  0.0, 0.0, 0.2)

    cmd_writer = cdr.TwistStampedWriter('robot1/base_link')

    def cmd_msg(k: int) -> Any:
        msg = TwistStamped()
        msg.header.stamp = time_msg(k * 10_000_000)
        msg.header.frame_id = 'robot1/base_link'
        msg.twist.linear.x = 0.1
        msg.twist.angular.z = 0.001 * k
        return msg

    def cmd_bytes(k: int) -> bytes:
        return cmd_writer.encode(k * 10_000_000, 0.1, 0.0, 0.0, 0.0, 0.0, 0.001 * k)

    tf = tf_message([transform('robot1/odom', 'robot1/base_link', time_msg(0), 0.0, 0.0, 0.0)])
    tf_writer = cdr.TransformWriter('robot1/odom', 'robot1/base_link')

    def tf_msg(k: int) -> Any:
        t = tf.transforms[0]
        t.header.stamp = time_msg(k * 10_000_000)
        t.transform.translation.x = 0.001 * k
        t.transform.translation.y = 0.002 * k
        t.transform.rotation.z = math.sin(0.0005 * k)
        t.transform.rotation.w = math.cos(0.0005 * k)
        return tf

    def tf_bytes(k: int) -> bytes:
        return tf_writer.encode(k * 10_000_000, 0.001 * k, 0.002 * k, 0.0, 0.0, 0.0,
                                math.sin(0.0005 * k), math.cos(0.0005 * k))

    joints = JointState()
    joints.name = ['wheel_left_joint', 'wheel_right_joint']
    joint_writer = cdr.JointStateWriter('', joints.name)

    def joint_msg(k: int) -> Any:
        joints.header.stamp = time_msg(k * 10_000_000)
        joints.position = [0.01 * k, 0.02 * k]
        joints.velocity = [1.0, 2.0]
        return joints

    def joint_bytes(k: int) -> bytes:
        return joint_writer.encode(k * 10_000_000, (0.01 * k, 0.02 * k), (1.0, 2.0))

    pose_writer = cdr.PoseStampedWriter('world')

    def pose_msg(k: int) -> Any:
        msg = PoseStamped()
        msg.header.stamp = time_msg(k * 10_000_000)
        msg.header.frame_id = 'world'
        msg.pose.position.x = 0.001 * k
        msg.pose.orientation.z = math.sin(0.0005 * k)
        msg.pose.orientation.w = math.cos(0.0005 * k)
        return msg

    def pose_bytes(k: int) -> bytes:
        return pose_writer.encode(k * 10_000_000, 0.001 * k, 0.0, 0.0, 0.0, 0.0,
                                  math.sin(0.0005 * k), math.cos(0.0005 * k))

    return {'nav_msgs/Odometry': (Odometry, odom_msg, odom_bytes),
            'geometry_msgs/TwistStamped': (TwistStamped, cmd_msg, cmd_bytes),
            'tf2_msgs/TFMessage (1 transform)': (TFMessage, tf_msg, tf_bytes),
            'sensor_msgs/JointState (2 joints)': (JointState, joint_msg, joint_bytes),
            'geometry_msgs/PoseStamped': (PoseStamped, pose_msg, pose_bytes)}


def _per_message(publish: Callable[[Any], None], make: Callable[[int], Any], count: int) -> float:
    """Median over 5 rounds of the cost of make + publish [us per message]."""
    rounds = []
    for _ in range(5):
        start = time.perf_counter()
        for k in range(count):
            publish(make(k))
        rounds.append((time.perf_counter() - start) / count * 1e6)
    return sorted(rounds)[2]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--count', type=int, default=5000, help='messages per round')
    args = parser.parse_args()
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(os.environ.get('ROS_DOMAIN_ID', '97')))
    node = rclpy.create_node('publish_cost', context=context)
    print(f'{"message":36} {"object + publish(msg)":>22} {"CDR + publish(bytes)":>21} '
          f'{"ratio":>6}')
    try:
        for i, (name, (kind, as_msg, as_bytes)) in enumerate(_cases().items()):
            topic = f'/publish_cost/t{i}'
            pub = node.create_publisher(kind, topic, QoSProfile(depth=50))
            node.create_subscription(kind, topic, lambda _: None, QoSProfile(depth=50), raw=True)
            time.sleep(0.3)                      # let the pair match
            before = _per_message(pub.publish, as_msg, args.count)
            after = _per_message(pub.publish, as_bytes, args.count)
            print(f'{name:36} {before:19.2f} us {after:18.2f} us {before / after:5.1f}x')
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    return 0


if __name__ == '__main__':
    sys.exit(main())
