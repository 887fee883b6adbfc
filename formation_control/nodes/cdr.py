"""The few fields a hot path needs, read straight from a serialized message.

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
from typing import Any, Callable, List, Sequence, Tuple, cast

from geometry_msgs.msg import PoseStamped, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message

from formation_control.core.stamps import from_ns, to_ns

#: (stamp [ns], x [m], y [m], qx, qy, qz, qw)
OdometryPose = Tuple[int, float, float, float, float, float, float]
#: (stamp [ns], x, y, z [m], qx, qy, qz, qw) of a PoseStamped
StampedPose = Tuple[int, float, float, float, float, float, float, float]
#: (stamp [ns], linear x, y, z [m/s], angular x, y, z [rad/s]) of a TwistStamped
StampedTwist = Tuple[int, float, float, float, float, float, float]

_ENCAPSULATION = {   # second byte of the RTPS encapsulation header: (byte order, max alignment)
    0x00: ('>', 8), 0x01: ('<', 8),     # CDR (XCDR1) big / little endian
    0x06: ('>', 4), 0x07: ('<', 4),     # XCDR2 plain, big / little endian
}
_HEADER = 4   # encapsulation header; CDR alignment counts from after it


def _string_end(data: bytes, offset: int, order: str) -> int:
    """Offset just past a CDR string (uint32 length incl. the NUL, then the bytes)."""
    offset = (offset + 3) & ~3
    (length,) = struct.unpack_from(order + 'I', data, _HEADER + offset)
    return offset + 4 + int(length)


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
    return to_ns(sec, nanosec), x, y, qx, qy, qz, qw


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
        msg = deserialize_message(data, msg_type)
        return (_stamp(msg),) + fields(msg)
    return (stamp,) + values


def pose_stamped(data: bytes) -> StampedPose:
    """Stamp, position and orientation of a serialized geometry_msgs/PoseStamped."""
    return cast(StampedPose, _stamped(data, 7, PoseStamped, lambda m: (
        m.pose.position.x, m.pose.position.y, m.pose.position.z, m.pose.orientation.x,
        m.pose.orientation.y, m.pose.orientation.z, m.pose.orientation.w)))


def twist_stamped(data: bytes) -> StampedTwist:
    """Stamp, linear and angular velocity of a serialized geometry_msgs/TwistStamped."""
    return cast(StampedTwist, _stamped(data, 6, TwistStamped, lambda m: (
        m.twist.linear.x, m.twist.linear.y, m.twist.linear.z, m.twist.angular.x,
        m.twist.angular.y, m.twist.angular.z)))


def _stamp(msg: object) -> int:
    stamp = msg.header.stamp  # type: ignore[attr-defined]
    return to_ns(stamp.sec, stamp.nanosec)


def _slow_odometry_pose(data: bytes) -> OdometryPose:
    msg = deserialize_message(data, Odometry)
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    return _stamp(msg), p.x, p.y, q.x, q.y, q.z, q.w


def header_stamp(data: bytes) -> int:
    """The stamp [ns] of a serialized message whose first field is a std_msgs/Header or a
    builtin_interfaces/Time (a rosgraph_msgs/Clock); -1 when it cannot be read."""
    return stamp_at(data, _HEADER)


def stamp_at(data: bytes, offset: int) -> int:
    """The builtin_interfaces/Time [ns] at byte ``offset`` of a serialized message (4: the
    first field, right after the encapsulation header); -1 when it cannot be read (an
    encapsulation other than plain CDR / XCDR2, a message too short)."""
    try:
        order, _ = _ENCAPSULATION[data[1]]
        sec, nanosec = struct.unpack_from(order + 'iI', data, offset)
    except (KeyError, IndexError, struct.error):
        return -1
    return to_ns(sec, nanosec)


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


# --- writing: the hot-path messages straight to CDR ---------------------------------------------
# rclpy's Publisher.publish(msg) converts the Python message to C and serialises it: 11-20 us
# for a TwistStamped or an Odometry. Publisher.publish(bytes) sends serialized bytes as they
# are (4 us). The writers below pack a whole message with one precompiled struct: the frame
# names are fixed when a writer is made, the numbers are packed per message. CDR as rmw_fastrtps
# writes it: XCDR1 little endian (encapsulation 00 01 00 00), alignment counted from after the
# encapsulation, padding bytes zero, covariances zero.

ENCAPSULATION_LE = b'\x00\x01\x00\x00'


class _Layout:
    """A struct format for one CDR message, built field by field: the offsets of alignment
    are known because every string in it is fixed when the writer is made."""

    def __init__(self) -> None:
        self.fmt = '<4s'
        self.offset = 0                 # from after the encapsulation header
        self.padding: List[range] = []  # byte positions (from the message's start) of padding

    def align(self, size: int) -> None:
        pad = -self.offset % size
        if pad:
            self.fmt += f'{pad}x'
            self.padding.append(range(4 + self.offset, 4 + self.offset + pad))
            self.offset += pad

    def add(self, code: str, size: int, alignment: int) -> None:
        self.align(alignment)
        self.fmt += code
        self.offset += size

    def string(self, text: str) -> bytes:
        """A string field; returns the bytes (with the NUL) that its ``Ns`` takes."""
        data = text.encode() + b'\0'
        self.add(f'I{len(data)}s', 4 + len(data), 4)
        return data

    def stamp(self) -> None:
        self.add('iI', 8, 4)

    def doubles(self, count: int) -> None:
        self.add(f'{count}d', 8 * count, 8)

    def zeros(self, count: int) -> None:
        """``count`` float64 that are always 0 (a covariance)."""
        self.align(8)
        self.fmt += f'{8 * count}x'
        self.offset += 8 * count

    def compile(self) -> struct.Struct:
        return struct.Struct(self.fmt)


def _split(stamp_ns: int) -> Tuple[int, int]:
    return from_ns(stamp_ns)


class OdometryWriter:
    """nav_msgs/msg/Odometry with fixed frames and zero covariances."""

    def __init__(self, frame_id: str, child_frame_id: str) -> None:
        layout = _Layout()
        layout.stamp()
        self._frame = layout.string(frame_id)
        self._child = layout.string(child_frame_id)
        layout.doubles(7)           # pose.pose: position, orientation
        layout.zeros(36)            # pose.covariance
        layout.doubles(6)           # twist.twist: linear, angular
        layout.zeros(36)            # twist.covariance
        self._struct = layout.compile()
        self.padding = layout.padding

    def encode(self, stamp_ns: int, x: float, y: float, z: float, qx: float, qy: float,
               qz: float, qw: float, vx: float, vy: float, vz: float, wx: float, wy: float,
               wz: float) -> bytes:
        """The message at ``stamp_ns`` [ns]: position [m], orientation (quaternion), linear
        [m/s] and angular [rad/s] velocity."""
        sec, nanosec = _split(stamp_ns)
        return self._struct.pack(ENCAPSULATION_LE, sec, nanosec, len(self._frame), self._frame,
                                 len(self._child), self._child, x, y, z, qx, qy, qz, qw,
                                 vx, vy, vz, wx, wy, wz)


_CLOCK = struct.Struct('<4siI')


def clock_bytes(stamp_ns: int) -> bytes:
    """rosgraph_msgs/msg/Clock at ``stamp_ns`` [ns]."""
    sec, nanosec = _split(stamp_ns)
    return _CLOCK.pack(ENCAPSULATION_LE, sec, nanosec)


class TwistStampedWriter:
    """geometry_msgs/msg/TwistStamped with a fixed frame."""

    def __init__(self, frame_id: str) -> None:
        layout = _Layout()
        layout.stamp()
        self._frame = layout.string(frame_id)
        layout.doubles(6)
        self._struct = layout.compile()
        self.padding = layout.padding

    def encode(self, stamp_ns: int, vx: float, vy: float, vz: float, wx: float, wy: float,
               wz: float) -> bytes:
        """The command at ``stamp_ns`` [ns]: linear [m/s], angular [rad/s]."""
        sec, nanosec = _split(stamp_ns)
        return self._struct.pack(ENCAPSULATION_LE, sec, nanosec, len(self._frame), self._frame,
                                 vx, vy, vz, wx, wy, wz)


class TwistWriter:
    """geometry_msgs/msg/Twist."""

    def __init__(self) -> None:
        layout = _Layout()
        layout.doubles(6)
        self._struct = layout.compile()
        self.padding = layout.padding

    def encode(self, vx: float, vy: float, vz: float, wx: float, wy: float,
               wz: float) -> bytes:
        """Linear [m/s] and angular [rad/s] velocity."""
        return self._struct.pack(ENCAPSULATION_LE, vx, vy, vz, wx, wy, wz)


class PoseStampedWriter:
    """geometry_msgs/msg/PoseStamped with a fixed frame."""

    def __init__(self, frame_id: str) -> None:
        layout = _Layout()
        layout.stamp()
        self._frame = layout.string(frame_id)
        layout.doubles(7)
        self._struct = layout.compile()
        self.padding = layout.padding

    def encode(self, stamp_ns: int, x: float, y: float, z: float, qx: float, qy: float,
               qz: float, qw: float) -> bytes:
        """The pose at ``stamp_ns`` [ns]: position [m], orientation (quaternion)."""
        sec, nanosec = _split(stamp_ns)
        return self._struct.pack(ENCAPSULATION_LE, sec, nanosec, len(self._frame), self._frame,
                                 x, y, z, qx, qy, qz, qw)


class TransformWriter:
    """tf2_msgs/msg/TFMessage holding one transform between fixed frames."""

    def __init__(self, frame_id: str, child_frame_id: str) -> None:
        layout = _Layout()
        layout.add('I', 4, 4)       # sequence length: 1
        layout.stamp()
        self._frame = layout.string(frame_id)
        self._child = layout.string(child_frame_id)
        layout.doubles(7)           # translation, rotation
        self._struct = layout.compile()
        self.padding = layout.padding

    def encode(self, stamp_ns: int, x: float, y: float, z: float, qx: float, qy: float,
               qz: float, qw: float) -> bytes:
        """The transform at ``stamp_ns`` [ns]: translation [m], rotation (quaternion)."""
        sec, nanosec = _split(stamp_ns)
        return self._struct.pack(ENCAPSULATION_LE, 1, sec, nanosec, len(self._frame),
                                 self._frame, len(self._child), self._child, x, y, z, qx, qy,
                                 qz, qw)


class JointStateWriter:
    """sensor_msgs/msg/JointState with a fixed frame and joint names: the velocity of every
    joint, its position too when ``positions`` (else none), no efforts."""

    def __init__(self, frame_id: str, names: Sequence[str], positions: bool = True) -> None:
        count = len(names)
        layout = _Layout()
        layout.stamp()
        self._frame = layout.string(frame_id)
        layout.add('I', 4, 4)
        self._names_args: List[Any] = []
        for name in names:
            data = layout.string(name)
            self._names_args += [len(data), data]
        layout.add('I', 4, 4)
        if count and positions:
            layout.doubles(count)   # position
        layout.add('I', 4, 4)
        if count:
            layout.doubles(count)   # velocity
        layout.add('I', 4, 4)       # effort: empty
        self._count = count
        self._positions = positions
        self._struct = layout.compile()
        self.padding = layout.padding

    def encode(self, stamp_ns: int, position: Sequence[float],
               velocity: Sequence[float]) -> bytes:
        """The joints at ``stamp_ns`` [ns]: positions [rad] (empty without ``positions``),
        velocities [rad/s], in the order of the names."""
        want = self._count if self._positions else 0
        if len(position) != want or len(velocity) != self._count:
            raise ValueError(f'{self._count} joints: got {len(position)} positions and '
                             f'{len(velocity)} velocities')
        sec, nanosec = _split(stamp_ns)
        return self._struct.pack(ENCAPSULATION_LE, sec, nanosec, len(self._frame), self._frame,
                                 self._count, *self._names_args, want, *position,
                                 self._count, *velocity, 0)
