"""odometry_pose reads the same stamp and pose from a serialized Odometry as rclpy does."""
import math
import random
import struct

import pytest
from geometry_msgs.msg import PoseStamped, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.serialization import serialize_message

from formation_control.nodes.cdr import odometry_pose, pose_stamped, twist_stamped


def _odometry(rng, frame, child):
    msg = Odometry()
    msg.header.stamp.sec = rng.randrange(0, 2**31)
    msg.header.stamp.nanosec = rng.randrange(0, 10**9)
    msg.header.frame_id = frame
    msg.child_frame_id = child
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    p.x, p.y, p.z = (rng.uniform(-1e3, 1e3) for _ in range(3))
    q.x, q.y, q.z, q.w = (rng.uniform(-1, 1) for _ in range(4))
    msg.pose.covariance[0] = 7.0
    msg.twist.twist.angular.z = rng.uniform(-5, 5)
    return msg


@pytest.mark.parametrize('frame_len', range(0, 9))
@pytest.mark.parametrize('child_len', range(0, 9))
def test_equals_rclpy_for_every_string_padding(frame_len, child_len):
    rng = random.Random(frame_len * 17 + child_len)
    msg = _odometry(rng, 'f' * frame_len, 'c' * child_len)
    stamp, x, y, qx, qy, qz, qw = odometry_pose(serialize_message(msg))
    assert stamp == msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    assert (x, y, qx, qy, qz, qw) == (p.x, p.y, q.x, q.y, q.z, q.w)   # bit for bit


def test_big_endian_and_short_buffers():
    msg = _odometry(random.Random(1), 'robot1/odom', 'robot1/base_link')
    data = bytearray(serialize_message(msg))
    assert data[1] == 1                         # little-endian CDR from rmw
    expected = odometry_pose(bytes(data))
    # the same message written big endian: swap every field the reader touches
    be = bytearray(data)
    be[1] = 0
    sec, nsec = struct.unpack_from('<iI', data, 4)
    struct.pack_into('>iI', be, 4, sec, nsec)
    off = 8
    for _ in range(2):
        off = (off + 3) & ~3
        (n,) = struct.unpack_from('<I', data, 4 + off)
        struct.pack_into('>I', be, 4 + off, n)
        off += 4 + n
    off = (off + 7) & ~7
    struct.pack_into('>7d', be, 4 + off, *struct.unpack_from('<7d', data, 4 + off))
    assert odometry_pose(bytes(be)) == expected
    # too short for the fast path: rclpy's deserializer decides (and refuses)
    with pytest.raises(Exception):
        odometry_pose(b'\x00\x01')
    assert math.isfinite(expected[1])


@pytest.mark.parametrize('frame_len', range(0, 9))
def test_pose_and_twist_stamped_equal_rclpy(frame_len):
    rng = random.Random(frame_len)
    pose = PoseStamped()
    pose.header.stamp.sec, pose.header.stamp.nanosec = 1234, rng.randrange(10**9)
    pose.header.frame_id = 'w' * frame_len
    p, q = pose.pose.position, pose.pose.orientation
    p.x, p.y, p.z, q.x, q.y, q.z, q.w = (rng.uniform(-9, 9) for _ in range(7))
    assert pose_stamped(serialize_message(pose)) == (
        1234 * 10**9 + pose.header.stamp.nanosec, p.x, p.y, p.z, q.x, q.y, q.z, q.w)
    twist = TwistStamped()
    twist.header.stamp.sec, twist.header.stamp.nanosec = 7, 5
    twist.header.frame_id = 'b' * frame_len
    lin, ang = twist.twist.linear, twist.twist.angular
    lin.x, lin.y, lin.z, ang.x, ang.y, ang.z = (rng.uniform(-9, 9) for _ in range(6))
    lin.x = float('nan') if frame_len == 3 else lin.x      # NaN passes through for the caller
    got = twist_stamped(serialize_message(twist))
    assert got[0] == 7 * 10**9 + 5 and got[2:] == (lin.y, lin.z, ang.x, ang.y, ang.z)
    assert (math.isnan(got[1]) and math.isnan(lin.x)) or got[1] == lin.x
