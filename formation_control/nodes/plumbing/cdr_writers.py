"""The hot-path messages packed straight to CDR bytes (what ``serialized_publish`` sends).

rclpy's Publisher.publish(msg) converts the Python message to C and serialises it: 11-20 us
for a TwistStamped or an Odometry. Publisher.publish(bytes) sends serialized bytes as they
are (4 us). The writers here pack a whole message with one precompiled struct: the frame
names are fixed when a writer is made, the numbers are packed per message. CDR as rmw_fastrtps
writes it: XCDR1 little endian (encapsulation 00 01 00 00), alignment counted from after the
encapsulation, padding bytes zero, covariances zero. The reading side is
:mod:`formation_control.nodes.plumbing.cdr_readers`.
"""
from __future__ import annotations

import struct
from typing import Any, List, Sequence, Tuple

from formation_control.core.inputs.stamps import from_ns

ENCAPSULATION_LE = b'\x00\x01\x00\x00'


class CdrLayout:
    """A struct format for one CDR message, built field by field: the offsets of alignment
    are known because every string in it is fixed when the writer is made."""

    def __init__(self) -> None:
        self.fmt = '<4s'
        self.offset = 0                 # from after the encapsulation header
        self.padding: List[range] = []  # byte positions (from the message's start) of padding
        #: where each stamp and each run of doubles starts [bytes from the message's start]:
        #: what a compiled hot path writes into a template (core.wire.cdr)
        self.marks: List[int] = []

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
        self.align(4)
        self.marks.append(4 + self.offset)
        self.add('iI', 8, 4)

    def doubles(self, count: int) -> None:
        self.align(8)
        self.marks.append(4 + self.offset)
        self.add(f'{count}d', 8 * count, 8)

    def zeros(self, count: int) -> None:
        """``count`` float64 that are always 0 (a covariance)."""
        self.align(8)
        self.fmt += f'{8 * count}x'
        self.offset += 8 * count

    def compile(self) -> struct.Struct:
        """The struct, padded with zeros to a whole number of 4-byte words. Fast DDS pads a
        payload it sends to another process so (a 2 897-byte /diagnostics array was recorded
        as 2 900 bytes by a recorder in another process, as 2 897 in the same one): padded
        here, a message is the same bytes whichever process its subscriber is in."""
        tail = -self.offset % 4
        if tail:
            self.padding.append(range(4 + self.offset, 4 + self.offset + tail))
            self.offset += tail
            self.fmt += f'{tail}x'
        return struct.Struct(self.fmt)


def _split(stamp_ns: int) -> Tuple[int, int]:
    return from_ns(stamp_ns)


class OdometryWriter:
    """nav_msgs/msg/Odometry with fixed frames and zero covariances."""

    def __init__(self, frame_id: str, child_frame_id: str) -> None:
        layout = CdrLayout()
        layout.stamp()
        self._frame = layout.string(frame_id)
        self._child = layout.string(child_frame_id)
        layout.doubles(7)           # pose.pose: position, orientation
        layout.zeros(36)            # pose.covariance
        layout.doubles(6)           # twist.twist: linear, angular
        layout.zeros(36)            # twist.covariance
        self._struct = layout.compile()
        self.padding = layout.padding
        self.marks = tuple(layout.marks)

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


class _StampedDoubles:
    """A message of a header with a fixed frame and ``count`` float64 (TwistStamped,
    Vector3Stamped, PoseStamped): one layout, packed per message."""

    def __init__(self, frame_id: str, count: int) -> None:
        layout = CdrLayout()
        layout.stamp()
        self._frame = layout.string(frame_id)
        layout.doubles(count)
        self._struct = layout.compile()
        self.padding = layout.padding
        self.marks = tuple(layout.marks)

    def _pack(self, stamp_ns: int, *values: float) -> bytes:
        sec, nanosec = _split(stamp_ns)
        return self._struct.pack(ENCAPSULATION_LE, sec, nanosec, len(self._frame), self._frame,
                                 *values)


class TwistStampedWriter(_StampedDoubles):
    """geometry_msgs/msg/TwistStamped with a fixed frame."""

    def __init__(self, frame_id: str) -> None:
        super().__init__(frame_id, 6)

    def encode(self, stamp_ns: int, vx: float, vy: float, vz: float, wx: float, wy: float,
               wz: float) -> bytes:
        """The command at ``stamp_ns`` [ns]: linear [m/s], angular [rad/s]."""
        return self._pack(stamp_ns, vx, vy, vz, wx, wy, wz)


class Vector3StampedWriter(_StampedDoubles):
    """geometry_msgs/msg/Vector3Stamped with a fixed frame (the checker's formation errors)."""

    def __init__(self, frame_id: str) -> None:
        super().__init__(frame_id, 3)

    def encode(self, stamp_ns: int, x: float, y: float, z: float) -> bytes:
        """The vector at ``stamp_ns`` [ns]."""
        return self._pack(stamp_ns, x, y, z)


class TwistWriter:
    """geometry_msgs/msg/Twist."""

    def __init__(self) -> None:
        layout = CdrLayout()
        layout.doubles(6)
        self._struct = layout.compile()
        self.padding = layout.padding
        self.marks = tuple(layout.marks)

    def encode(self, vx: float, vy: float, vz: float, wx: float, wy: float,
               wz: float) -> bytes:
        """Linear [m/s] and angular [rad/s] velocity."""
        return self._struct.pack(ENCAPSULATION_LE, vx, vy, vz, wx, wy, wz)


class PoseStampedWriter(_StampedDoubles):
    """geometry_msgs/msg/PoseStamped with a fixed frame."""

    def __init__(self, frame_id: str) -> None:
        super().__init__(frame_id, 7)

    def encode(self, stamp_ns: int, x: float, y: float, z: float, qx: float, qy: float,
               qz: float, qw: float) -> bytes:
        """The pose at ``stamp_ns`` [ns]: position [m], orientation (quaternion)."""
        return self._pack(stamp_ns, x, y, z, qx, qy, qz, qw)


class TransformWriter:
    """tf2_msgs/msg/TFMessage holding one transform between fixed frames."""

    def __init__(self, frame_id: str, child_frame_id: str) -> None:
        layout = CdrLayout()
        layout.add('I', 4, 4)       # sequence length: 1
        layout.stamp()
        self._frame = layout.string(frame_id)
        self._child = layout.string(child_frame_id)
        layout.doubles(7)           # translation, rotation
        self._struct = layout.compile()
        self.padding = layout.padding
        self.marks = tuple(layout.marks)

    def encode(self, stamp_ns: int, x: float, y: float, z: float, qx: float, qy: float,
               qz: float, qw: float) -> bytes:
        """The transform at ``stamp_ns`` [ns]: translation [m], rotation (quaternion)."""
        sec, nanosec = _split(stamp_ns)
        return self._struct.pack(ENCAPSULATION_LE, 1, sec, nanosec, len(self._frame),
                                 self._frame, len(self._child), self._child, x, y, z, qx, qy,
                                 qz, qw)


class PathWriter:
    """nav_msgs/msg/Path whose header and poses are all in one fixed frame: the struct of a
    path of n poses is built when n changes (a robot's path grows to its length, then stays)."""

    def __init__(self, frame_id: str) -> None:
        self.frame_id = frame_id
        self._frame = frame_id.encode() + b'\0'
        self._count = -1
        self._struct = struct.Struct('<')

    def _layout(self, count: int) -> struct.Struct:
        if count != self._count:
            layout = CdrLayout()
            layout.stamp()
            layout.string(self.frame_id)
            layout.add('I', 4, 4)
            for _ in range(count):
                layout.stamp()
                layout.string(self.frame_id)
                layout.doubles(7)
            self._count, self._struct = count, layout.compile()
        return self._struct

    def encode(self, stamp_ns: int, poses: Sequence[Tuple[int, float, float, float, float]]
               ) -> bytes:
        """The path at ``stamp_ns`` [ns] of ``poses``: (stamp [ns], x [m], y [m], qz, qw) each
        (a planar pose: z, qx, qy are 0)."""
        frame, size = self._frame, len(self._frame)
        values: List[Any] = [ENCAPSULATION_LE, *_split(stamp_ns), size, frame, len(poses)]
        for ns, x, y, qz, qw in poses:
            values += [*_split(ns), size, frame, x, y, 0.0, 0.0, 0.0, qz, qw]
        return self._layout(len(poses)).pack(*values)


class JointStateWriter:
    """sensor_msgs/msg/JointState with a fixed frame and joint names: the velocity of every
    joint, its position too when ``positions`` (else none), no efforts."""

    def __init__(self, frame_id: str, names: Sequence[str], positions: bool = True) -> None:
        count = len(names)
        layout = CdrLayout()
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
        self.marks = tuple(layout.marks)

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
