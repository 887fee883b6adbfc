"""The few fields a hot path needs, read straight from a serialized message.

Deserializing a ``nav_msgs/msg/Odometry`` in rclpy costs about 50 us (it builds two
36-element covariance arrays and nine sub-messages); with 20 followers at 100 Hz the
controllers and the checker did that 4 000 times a second, a fifth of a core. The state a
controller or the checker uses (stamp, position, orientation) sits at the front of the CDR
stream, after two strings, so it is read with one ``struct`` call instead. Anything this reader
does not know (another encapsulation, a short buffer) falls back to ``deserialize_message``.
"""
from __future__ import annotations

import struct
from typing import Tuple

from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message

#: (stamp [ns], x [m], y [m], qx, qy, qz, qw)
OdometryPose = Tuple[int, float, float, float, float, float, float]

_ENCAPSULATION = {   # second byte of the RTPS encapsulation header: (byte order, max alignment)
    0x00: ('>', 8), 0x01: ('<', 8),     # CDR (XCDR1) big / little endian
    0x06: ('>', 4), 0x07: ('<', 4),     # XCDR2 plain, big / little endian
}
_HEADER = 4   # encapsulation header; CDR alignment counts from after it


def _string_end(data: bytes, offset: int, order: str) -> int:
    """Offset just past a CDR string (uint32 length incl. the NUL, then the bytes)."""
    offset = (offset + 3) & ~3
    (length,) = struct.unpack_from(order + 'I', data, _HEADER + offset)
    return offset + 4 + length


def odometry_pose(data: bytes) -> OdometryPose:
    """Stamp, position (x, y) and orientation quaternion of a serialized Odometry."""
    try:
        order, align = _ENCAPSULATION[data[1]]
        sec, nanosec = struct.unpack_from(order + 'iI', data, _HEADER)
        offset = _string_end(data, 8, order)            # header.frame_id
        offset = _string_end(data, offset, order)       # child_frame_id
        offset = (offset + align - 1) & ~(align - 1)    # pose.pose: 7 float64
        x, y, _z, qx, qy, qz, qw = struct.unpack_from(order + '7d', data, _HEADER + offset)
    except (KeyError, IndexError, struct.error):
        return _slow_odometry_pose(data)
    return sec * 1_000_000_000 + nanosec, x, y, qx, qy, qz, qw


def _slow_odometry_pose(data: bytes) -> OdometryPose:
    msg = deserialize_message(data, Odometry)
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
    return stamp, p.x, p.y, q.x, q.y, q.z, q.w
