"""CDR fields of a serialized message, read from and written into a ``uint8`` array by
:func:`formation_control.core._jit.jitable` functions: what the nodes' compiled hot paths
(:mod:`formation_control.core.hot_path`) use in place of ``struct``.

Only the encoding rmw_fastrtps sends is read here: XCDR1 little endian (encapsulation
``00 01 00 00``), alignment counted from after the 4-byte encapsulation header. Offsets are
from the start of the message (the header included). Anything else (another encoding, a short
buffer, a string longer than the message) reads as not here (``-1`` or ``False``): the caller
then takes the Python path (``nodes.plumbing.cdr_readers``), which knows every encoding and
says why it refuses.
"""
from __future__ import annotations

from typing import Any, Tuple

import numpy as np

from formation_control.core._jit import jitable

#: The encapsulation header [bytes]; CDR alignment counts from after it.
HEADER = 4
#: nanoseconds per second, as an integer (builtin_interfaces/Time).
NS = 1_000_000_000


@jitable
def plain_cdr(buf: Any) -> bool:
    """The message is XCDR1 little endian and holds at least a header stamp."""
    return bool(buf.shape[0] >= HEADER + 8 and buf[0] == 0 and buf[1] == 1)


@jitable
def u32_at(buf: Any, offset: int) -> int:
    """The uint32 at ``offset`` [bytes]."""
    return int(buf[offset:offset + 4].view(np.uint32)[0])


@jitable
def f64_at(buf: Any, offset: int) -> float:
    """The float64 at ``offset`` [bytes]."""
    return float(buf[offset:offset + 8].view(np.float64)[0])


@jitable
def stamp_at(buf: Any, offset: int) -> int:
    """The builtin_interfaces/Time at ``offset`` [bytes] in integer nanoseconds (sec int32,
    nanosec uint32)."""
    sec = int(buf[offset:offset + 4].view(np.int32)[0])
    return sec * NS + u32_at(buf, offset + 4)


@jitable
def aligned(offset: int, size: int) -> int:
    """``offset`` [bytes from the message start] moved up to CDR alignment ``size``."""
    body = offset - HEADER
    return HEADER + ((body + size - 1) // size) * size


@jitable
def string_end(buf: Any, offset: int) -> int:
    """The offset just past the CDR string (uint32 length with the NUL, then the bytes) at
    ``offset`` (aligned to 4 here); -1 when it runs past the message."""
    start = aligned(offset, 4)
    if start + 4 > buf.shape[0]:
        return -1
    end = start + 4 + u32_at(buf, start)
    return end if end <= buf.shape[0] else -1


@jitable
def doubles_after(buf: Any, offset: int, count: int) -> int:
    """The offset of ``count`` float64 that follow ``offset`` (aligned to 8); -1 when they run
    past the message."""
    start = aligned(offset, 8)
    return start if offset >= 0 and start + 8 * count <= buf.shape[0] else -1


@jitable
def header_doubles(buf: Any, count: int) -> Tuple[int, int]:
    """(stamp [ns], offset of the ``count`` float64 right after a std_msgs/Header), or
    (-1, -1) when the message is not plain CDR or too short."""
    if not plain_cdr(buf):
        return -1, -1
    at = doubles_after(buf, string_end(buf, HEADER + 8), count)
    if at < 0:
        return -1, -1
    return stamp_at(buf, HEADER), at


@jitable
def odometry_pose_at(buf: Any) -> Tuple[int, int]:
    """(stamp [ns], offset of pose.pose: 7 float64) of a nav_msgs/Odometry, or (-1, -1)."""
    if not plain_cdr(buf):
        return -1, -1
    frame_end = string_end(buf, HEADER + 8)                   # header.frame_id
    child_end = string_end(buf, frame_end) if frame_end >= 0 else -1   # child_frame_id
    at = doubles_after(buf, child_end, 7)
    if at < 0:
        return -1, -1
    return stamp_at(buf, HEADER), at


@jitable
def put_f64(out: Any, offset: int, value: float) -> None:
    """Write the float64 ``value`` at ``offset``."""
    out[offset:offset + 8].view(np.float64)[0] = value


@jitable
def put_stamp(out: Any, offset: int, stamp_ns: int) -> None:
    """Write a builtin_interfaces/Time of ``stamp_ns`` [ns] at ``offset`` (nanosec in
    [0, 1e9), as :func:`formation_control.core.inputs.stamps.from_ns`)."""
    out[offset:offset + 4].view(np.int32)[0] = stamp_ns // NS
    out[offset + 4:offset + 8].view(np.uint32)[0] = stamp_ns % NS
