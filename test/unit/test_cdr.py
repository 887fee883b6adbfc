"""odometry_pose reads the same stamp and pose from a serialized Odometry as rclpy does."""
import math
import random
import struct

import pytest
from geometry_msgs.msg import PoseStamped, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.serialization import serialize_message

from formation_control.nodes.plumbing.cdr_readers import odometry_pose, pose_stamped, twist_stamped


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
    got_pose = pose_stamped(serialize_message(pose))
    assert got_pose == (1234 * 10**9 + pose.header.stamp.nanosec, p.x, p.y, q.x, q.y, q.z, q.w)
    assert (got_pose.stamp, got_pose.x, got_pose.qw) == (got_pose[0], p.x, q.w)   # by name
    twist = TwistStamped()
    twist.header.stamp.sec, twist.header.stamp.nanosec = 7, 5
    twist.header.frame_id = 'b' * frame_len
    lin, ang = twist.twist.linear, twist.twist.angular
    lin.x, lin.y, lin.z, ang.x, ang.y, ang.z = (rng.uniform(-9, 9) for _ in range(6))
    lin.x = float('nan') if frame_len == 3 else lin.x      # NaN passes through for the caller
    got = twist_stamped(serialize_message(twist))
    assert got.stamp == 7 * 10**9 + 5 and got.omega == ang.z
    assert (math.isnan(got.v) and math.isnan(lin.x)) or got.v == lin.x


# --- the writers: our bytes against rclpy's, both ways ------------------------------------------
def _names(rng, count):
    return [''.join(rng.choice('abcdefgh_/') for _ in range(rng.randrange(0, 12)))
            for _ in range(count)]


def _writers(rng):
    """(writer, the numbers it encodes, the rclpy message with the same content)."""
    from sensor_msgs.msg import JointState
    from tf2_msgs.msg import TFMessage
    from geometry_msgs.msg import Twist, TransformStamped
    from formation_control.nodes.plumbing import cdr_writers as cdr
    stamp = rng.randrange(0, 2**31) * 10**9 + rng.randrange(0, 10**9)
    sec, nanosec = divmod(stamp, 10**9)
    frame, child = _names(rng, 2)
    values = [rng.uniform(-1e3, 1e3) for _ in range(13)]
    cases = []
    odom = Odometry()
    odom.header.stamp.sec, odom.header.stamp.nanosec = sec, nanosec
    odom.header.frame_id, odom.child_frame_id = frame, child
    p, q = odom.pose.pose.position, odom.pose.pose.orientation
    p.x, p.y, p.z, q.x, q.y, q.z, q.w = values[:7]
    t = odom.twist.twist
    t.linear.x, t.linear.y, t.linear.z, t.angular.x, t.angular.y, t.angular.z = values[7:13]
    cases.append((cdr.OdometryWriter(frame, child), (stamp, *values), odom))
    ts = TwistStamped()
    ts.header.stamp.sec, ts.header.stamp.nanosec, ts.header.frame_id = sec, nanosec, frame
    ts.twist = t
    cases.append((cdr.TwistStampedWriter(frame), (stamp, *values[7:13]), ts))
    from geometry_msgs.msg import Vector3Stamped
    vs = Vector3Stamped()
    vs.header.stamp.sec, vs.header.stamp.nanosec, vs.header.frame_id = sec, nanosec, frame
    vs.vector.x, vs.vector.y, vs.vector.z = values[:3]
    cases.append((cdr.Vector3StampedWriter(frame), (stamp, *values[:3]), vs))
    tw = Twist(linear=t.linear, angular=t.angular)
    cases.append((cdr.TwistWriter(), tuple(values[7:13]), tw))
    ps = PoseStamped()
    ps.header.stamp.sec, ps.header.stamp.nanosec, ps.header.frame_id = sec, nanosec, frame
    ps.pose = odom.pose.pose
    cases.append((cdr.PoseStampedWriter(frame), (stamp, *values[:7]), ps))
    tr = TransformStamped()
    tr.header.stamp.sec, tr.header.stamp.nanosec, tr.header.frame_id = sec, nanosec, frame
    tr.child_frame_id = child
    tr.transform.translation.x, tr.transform.translation.y, tr.transform.translation.z = \
        values[:3]
    r = tr.transform.rotation
    r.x, r.y, r.z, r.w = values[3:7]
    cases.append((cdr.TransformWriter(frame, child), (stamp, *values[:7]),
                  TFMessage(transforms=[tr])))
    joints = _names(rng, rng.randrange(0, 4))
    js = JointState(name=joints, position=values[:len(joints)],
                    velocity=values[7:7 + len(joints)])
    js.header.stamp.sec, js.header.stamp.nanosec, js.header.frame_id = sec, nanosec, frame
    cases.append((cdr.JointStateWriter(frame, joints),
                  (stamp, values[:len(joints)], values[7:7 + len(joints)]), js))
    commanded = JointState(name=joints, velocity=values[7:7 + len(joints)], header=js.header)
    cases.append((cdr.JointStateWriter(frame, joints, positions=False),
                  (stamp, [], values[7:7 + len(joints)]), commanded))
    return cases


@pytest.mark.parametrize('seed', range(40))
def test_writers_equal_rclpy_both_ways(seed):
    """rclpy reads our bytes as the same message; our bytes equal rclpy's except in the
    alignment padding (rclpy leaves it uninitialised) and the trailing padding rclpy adds."""
    from rclpy.serialization import deserialize_message
    for writer, args, msg in _writers(random.Random(seed)):
        ours = writer.encode(*args)
        assert deserialize_message(ours, type(msg)) == msg, type(msg).__name__
        theirs = serialize_message(msg)
        assert len(theirs) >= len(ours), type(msg).__name__     # rclpy pads the end
        padding = {i for span in writer.padding for i in span}
        assert all(ours[i] == 0 for i in padding)
        mismatch = [i for i in range(len(ours)) if i not in padding and ours[i] != theirs[i]]
        assert not mismatch, (type(msg).__name__, mismatch[:5])
        assert len(ours) % 4 == 0              # as a payload to another process is padded


def test_joint_state_writer_refuses_a_wrong_count():
    from formation_control.nodes.plumbing.cdr_writers import JointStateWriter
    with pytest.raises(ValueError, match='2 joints: got 1 positions'):
        JointStateWriter('', ['a', 'b']).encode(0, [1.0], [1.0, 2.0])


@pytest.mark.parametrize('seed', range(20))
def test_diagnostic_arrays_are_rclpys_with_zero_padding(seed):
    """The checker's /diagnostics as bytes: rclpy reads them as the array; where they differ
    from rclpy's own serialisation it is rclpy's uninitialised padding, zero in ours."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from rclpy.serialization import deserialize_message
    from formation_control.nodes.plumbing.cdr_arrays import diagnostic_array_bytes
    rng = random.Random(seed)

    def text():
        return ''.join(rng.choice('abc_: 0.9') for _ in range(rng.randrange(0, 12)))
    statuses = [DiagnosticStatus(level=bytes([rng.randrange(0, 4)]), name=text(),
                                 message=text(), hardware_id=text(),
                                 values=[KeyValue(key=text(), value=text())
                                         for _ in range(rng.randrange(0, 4))])
                for _ in range(rng.randrange(0, 6))]
    stamp = rng.randrange(0, 2**31) * 10**9 + rng.randrange(0, 10**9)
    msg = DiagnosticArray(status=statuses)
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp, 10**9)
    ours = diagnostic_array_bytes(stamp, statuses)
    assert deserialize_message(ours, DiagnosticArray) == msg
    theirs = serialize_message(msg)
    # rclpy leaves its padding as it was in memory and does not pad the end; ours is zero
    assert len(ours) == len(theirs) + (-len(theirs) % 4) and not any(ours[len(theirs):])
    assert all(ours[i] == 0 for i in range(len(theirs)) if ours[i] != theirs[i])
    assert diagnostic_array_bytes(stamp, statuses) == ours
