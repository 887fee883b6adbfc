"""The checker's arrays packed straight to CDR bytes: /formation/markers and /diagnostics.

Their shape changes with what they show (violations drawn, statuses, their strings), so the
layout is built per shape (per message for a diagnostics array); the numbers are packed with
one struct call, padding zero, as :mod:`formation_control.nodes.plumbing.cdr_writers` packs the
hot-path messages.
"""
from __future__ import annotations

import struct
from functools import partial
from typing import Any, List, Sequence, Tuple

from formation_control.core.inputs.stamps import from_ns
from formation_control.nodes.plumbing.cdr_writers import CdrLayout, ENCAPSULATION_LE


def _string(layout: CdrLayout, values: List[Any], text: str) -> None:
    """A string field into ``layout``, its length and bytes into ``values``."""
    data = layout.string(text)
    values.extend((len(data), data))


def _count(layout: CdrLayout, values: List[Any], n: int) -> None:
    """A sequence's length ``n`` into ``layout`` and ``values``."""
    layout.add('I', 4, 4)
    values.append(n)


class MarkerArrayWriter:
    """visualization_msgs/msg/MarkerArray of marker specs (see
    :class:`~formation_control.nodes.plumbing.visuals.MarkerSpec`), every marker in one frame,
    action ADD, lifetime 0, no colours per point, no texture or mesh. The layout is built once
    per shape (the frame, each marker's namespace, id, type, text and number of points) and the
    numbers are packed with one struct call: rclpy took 0.6-0.7 ms to convert and serialise an
    array of 22 markers, every ``markers_every`` steps of the checker."""

    def __init__(self) -> None:
        self._shape: Any = None
        self._struct = struct.Struct('')
        #: the values to pack, constants filled in once per shape; per marker, the index of
        #: its stamp and of its numbers
        self._values: List[Any] = []
        self._slots: List[Tuple[int, int]] = []
        #: the alignment padding of the last shape (byte ranges, zero)
        self.padding: List[range] = []

    def _build(self, frame: str, markers: Sequence[Any]) -> None:
        layout = CdrLayout()
        values: List[Any] = [ENCAPSULATION_LE]
        _count(layout, values, len(markers))
        self._slots = [_marker_layout(layout, values, frame, m) for m in markers]
        self._struct = layout.compile()
        self.padding = layout.padding
        self._values = values

    def encode(self, stamp_ns: int, frame: str, markers: Sequence[Any]) -> bytes:
        """The array of ``markers`` stamped ``stamp_ns`` [ns] in ``frame``."""
        shape = (frame, tuple((m.ns, m.id, m.kind, m.text, len(m.points)) for m in markers))
        if shape != self._shape:
            self._build(frame, markers)
            self._shape = shape
        sec, nanosec = from_ns(stamp_ns)
        values = self._values
        for m, (stamp_at, at) in zip(markers, self._slots):
            values[stamp_at] = sec
            values[stamp_at + 1] = nanosec
            values[at:at + 14] = (m.x, m.y, 0.0, 0.0, 0.0, m.qz, m.qw, *m.scale, *m.color)
            if m.points:
                values[at + 18:at + 18 + 3 * len(m.points)] = [
                    c for x, y in m.points for c in (x, y, 0.0)]
        return self._struct.pack(*values)


def _marker_layout(layout: CdrLayout, values: List[Any], frame: str, m: Any) -> Tuple[int, int]:
    """One visualization_msgs/msg/Marker of spec ``m`` added to ``layout``, its constants to
    ``values``; returns where its stamp and its numbers go in ``values``."""
    string, count = partial(_string, layout, values), partial(_count, layout, values)
    layout.stamp()                                          # header
    stamp_at = len(values)
    values += [0, 0]
    string(frame)
    string(m.ns)
    layout.add('3i', 12, 4)                                 # id, type, action ADD
    values += [m.id, m.kind, 0]
    numbers_at = len(values)
    layout.doubles(3 + 4 + 3)                               # pose, scale
    layout.add('4f', 16, 4)                                 # color
    values += [0.0] * 14
    layout.add('iI?', 9, 4)                                 # lifetime 0, frame_locked
    values += [0, 0, False]
    count(len(m.points))                                    # points
    if m.points:
        layout.doubles(3 * len(m.points))
        values += [0.0] * (3 * len(m.points))
    count(0)                                                # colors
    string('')                                              # texture_resource
    layout.stamp()                                          # texture: header, format, data
    values += [0, 0]
    string('')
    string('')
    count(0)
    count(0)                                                # uv_coordinates
    string(m.text)
    string('')                                              # mesh_resource
    string('')                                              # mesh_file: filename, data
    count(0)
    layout.add('?', 1, 1)                                   # mesh_use_embedded_materials
    values.append(False)
    return stamp_at, numbers_at


def diagnostic_array_bytes(stamp_ns: int, statuses: Sequence[Any]) -> bytes:
    """diagnostic_msgs/msg/DiagnosticArray of ``statuses`` (DiagnosticStatus messages: level,
    name, message, hardware_id, values as KeyValue) stamped ``stamp_ns`` [ns], empty frame:
    rclpy's serialiser leaves the padding after each status's level byte as it found it in
    memory, so two runs' equal arrays were not equal bytes."""
    layout = CdrLayout()
    values: List[Any] = [ENCAPSULATION_LE, *from_ns(stamp_ns)]

    string, count = partial(_string, layout, values), partial(_count, layout, values)
    layout.stamp()
    string('')                                              # header.frame_id
    count(len(statuses))
    for status in statuses:
        layout.add('B', 1, 1)
        values.append(int.from_bytes(bytes(status.level), 'little')
                      if isinstance(status.level, bytes) else int(status.level))
        string(status.name)
        string(status.message)
        string(status.hardware_id)
        count(len(status.values))
        for pair in status.values:
            string(pair.key)
            string(pair.value)
    return layout.compile().pack(*values)
