"""The few fields a hot path needs, read straight from a serialized message (the writing side is
:mod:`formation_control.nodes.plumbing.cdr_writers`).

Odometry, PoseStamped and TwistStamped as rmw_fastrtps sends them (CDR): the stamp and the
doubles the controller, the simulator and the checker use.

Deserializing a ``nav_msgs/msg/Odometry`` in rclpy costs about 50 us (it builds two
36-element covariance arrays and nine sub-messages); with 20 followers at 100 Hz the
controllers and the checker did that 4 000 times a second, a fifth of a core. The state a
controller or the checker uses (stamp, position, orientation) sits at the front of the CDR
stream, after two strings, so it is read with one ``struct`` call instead. Anything this reader
does not know (another encapsulation, a short buffer) falls back to ``deserialize_message``.
"""
from __future__ import annotations

import struct
from typing import Any, Callable, Tuple

from geometry_msgs.msg import PoseStamped, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message

from formation_control.core.inputs.stamps import NS_PER_S, to_ns
from formation_control.core.pose import StampedPose, StampedTwist

_ENCAPSULATION = {   # second byte of the RTPS encapsulation header: (byte order, max alignment)
    0x00: ('>', 8), 0x01: ('<', 8),     # CDR (XCDR1) big / little endian
    0x06: ('>', 4), 0x07: ('<', 4),     # XCDR2 plain, big / little endian
}
_HEADER = 4   # encapsulation header; CDR alignment counts from after it
#: a builtin_interfaces/Time (int32 sec, uint32 nanosec) per encapsulation
_TIME = {kind: struct.Struct(order + 'iI') for kind, (order, _) in _ENCAPSULATION.items()}


def _string_end(data: bytes, offset: int, order: str) -> int:
    """Offset just past a CDR string (uint32 length incl. the NUL, then the bytes)."""
    offset = (offset + 3) & ~3
    (length,) = struct.unpack_from(order + 'I', data, _HEADER + offset)
    return offset + 4 + int(length)


def odometry_pose(data: bytes) -> StampedPose:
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
    return StampedPose(to_ns(sec, nanosec), x, y, qx, qy, qz, qw)


def _header_and_doubles(data: bytes, count: int) -> Tuple[int, Tuple[float, ...]]:
    """Stamp [ns] and the ``count`` float64 right after a std_msgs/Header."""
    order, align = _ENCAPSULATION[data[1]]
    sec, nanosec = struct.unpack_from(order + 'iI', data, _HEADER)
    offset = _string_end(data, 8, order)                # header.frame_id
    offset = (offset + align - 1) & ~(align - 1)
    values = struct.unpack_from(f'{order}{count}d', data, _HEADER + offset)
    return to_ns(sec, nanosec), values


def _stamped(data: bytes, count: int, msg_type: Any, fields: Callable[[Any], Tuple[Any, ...]]
             ) -> Tuple[Any, ...]:
    """(stamp, the ``count`` doubles after the header); rclpy's deserializer (``fields`` of the
    message) when the fast path cannot read ``data``."""
    try:
        stamp, values = _header_and_doubles(data, count)
    except (KeyError, IndexError, struct.error):
        msg = _deserialize(data, msg_type)
        return (_stamp(msg),) + fields(msg)
    return (stamp,) + values


def pose_stamped(data: bytes) -> StampedPose:
    """Stamp, position (x, y; z is not used) and orientation of a serialized
    geometry_msgs/PoseStamped."""
    stamp, x, y, _z, qx, qy, qz, qw = _stamped(data, 7, PoseStamped, lambda m: (
        m.pose.position.x, m.pose.position.y, m.pose.position.z, m.pose.orientation.x,
        m.pose.orientation.y, m.pose.orientation.z, m.pose.orientation.w))
    return StampedPose(stamp, x, y, qx, qy, qz, qw)


def twist_stamped(data: bytes) -> StampedTwist:
    """Stamp, v (linear.x) and omega (angular.z) of a serialized geometry_msgs/TwistStamped."""
    stamp, v, _vy, _vz, _wx, _wy, omega = _stamped(data, 6, TwistStamped, lambda m: (
        m.twist.linear.x, m.twist.linear.y, m.twist.linear.z, m.twist.angular.x,
        m.twist.angular.y, m.twist.angular.z))
    return StampedTwist(stamp, v, omega)


class NotAMessage(ValueError):
    """Bytes that are not a serialized message of the type read (a hand-made publisher's):
    the caller counts them as refused."""


def _deserialize(data: bytes, msg_type: Any) -> Any:
    try:
        return deserialize_message(data, msg_type)
    except Exception as exc:  # noqa: BLE001 - rclpy's RMWError and its kin: one refusal
        raise NotAMessage(f'not a serialized {msg_type.__name__} ({len(data)} bytes)') from exc


def _stamp(msg: object) -> int:
    stamp = msg.header.stamp  # type: ignore[attr-defined]
    return to_ns(stamp.sec, stamp.nanosec)


def _slow_odometry_pose(data: bytes) -> StampedPose:
    msg = _deserialize(data, Odometry)
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    return StampedPose(_stamp(msg), p.x, p.y, q.x, q.y, q.z, q.w)


def header_stamp(data: bytes) -> int:
    """The stamp [ns] of a serialized message whose first field is a std_msgs/Header or a
    builtin_interfaces/Time (a rosgraph_msgs/Clock); -1 when it cannot be read."""
    return stamp_at(data, _HEADER)


def stamp_at(data: bytes, offset: int) -> int:
    """The builtin_interfaces/Time [ns] at byte ``offset`` of a serialized message (4: the
    first field, right after the encapsulation header); -1 when it cannot be read (an
    encapsulation other than plain CDR / XCDR2, a message too short)."""
    try:
        sec, nanosec = _TIME[data[1]].unpack_from(data, offset)
    except (KeyError, IndexError, struct.error):
        return -1
    return int(sec * NS_PER_S + nanosec)


def frame_id(data: bytes) -> str:
    """header.frame_id of a serialized message that starts with a std_msgs/Header ('' when it
    cannot be read)."""
    try:
        order, _ = _ENCAPSULATION[data[1]]
        (length,) = struct.unpack_from(order + 'I', data, _HEADER + 8)
        raw = data[_HEADER + 12:_HEADER + 12 + length]
        return raw.rstrip(b'\0').decode('utf-8', errors='replace') if len(raw) == length else ''
    except (KeyError, IndexError, struct.error):
        return ''


def child_frame_id(data: bytes) -> str:
    """child_frame_id of a serialized Odometry ('' when it cannot be read)."""
    try:
        order, _ = _ENCAPSULATION[data[1]]
        offset = _string_end(data, 8, order)            # past header.frame_id
        offset = (offset + 3) & ~3
        (length,) = struct.unpack_from(order + 'I', data, _HEADER + offset)
        raw = data[_HEADER + offset + 4:_HEADER + offset + 4 + length]
        return raw.rstrip(b'\0').decode('utf-8', errors='replace') if len(raw) == length else ''
    except (KeyError, IndexError, struct.error):
        return ''
