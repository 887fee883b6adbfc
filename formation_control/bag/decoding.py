"""Recorded CDR into messages: the typestore of a bag's own schemas (the Jazzy one for what they
lack), each message decoded on its own (an undecodable one is counted, never fatal), and the
topics whose type cannot be decoded or is not what the topic holds.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Dict, Iterator, Optional, Tuple

from rosbags.typesys import get_types_from_msg
from rosbags.typesys.store import Typestore

from formation_control.core.inputs.received import stamp_problem
from formation_control.core.inputs.stamps import stamp_seconds, yaw_of
from formation_control.bag.schemas import typestore
from formation_control.bag.container import RawMessage, _RawBag, _SEPARATOR, read_raw
from formation_control.core.topics import DIAGNOSTICS_TOPIC, REFERENCE_PATH_TOPIC


# --- decoding ----------------------------------------------------------------------------------
def _decoder(msgdefs: Dict[str, str]) -> Tuple[Typestore, Dict[str, str]]:
    """The Jazzy typestore, extended with the bag's own definitions of any other type."""
    store = typestore()
    failed: Dict[str, str] = {}
    for msgtype, text in msgdefs.items():
        if msgtype in store.types:
            continue
        if not text.strip():
            failed[msgtype] = 'no definition in the bag'
            continue
        try:
            parts = _SEPARATOR.split(text)
            types = dict(get_types_from_msg(parts[0], msgtype))
            for part in parts[1:]:
                head, _, body = part.strip().partition('\n')
                if head.startswith('MSG: '):
                    name = head[5:].strip()
                    if '/msg/' not in name:
                        name = name.replace('/', '/msg/', 1)
                    types.update(get_types_from_msg(body, name))
            store.register(types)
        except Exception as exc:  # a definition rosbags cannot parse: skip that type
            failed[msgtype] = f'cannot parse its definition ({" ".join(str(exc).split())})'
    return store, failed


def iter_decoded(path: Path) -> Iterator[Tuple[RawMessage, Any]]:
    """(raw message, deserialised message) for every decodable message."""
    raw = read_raw(path)
    store, failed = _decoder(raw.msgdefs)
    for m in raw.messages:
        if m.msgtype in failed or m.msgtype not in store.types:
            continue
        try:
            msg = deserialize(store, m.data, m.msgtype)
        except Exception:  # noqa: BLE001 - one corrupt message: the rest are read
            continue
        yield m, msg


def deserialize(store: Typestore, data: bytes, msgtype: str) -> Any:
    """The message in CDR ``data``. A serializer may pad the end to a multiple of 8 bytes
    (rclpy's ``serialize_message`` does, with uninitialised bytes), which the strict size check
    refuses: then the same bytes without 1 to 7 trailing ones are tried before giving up."""
    try:
        return store.deserialize_cdr(data, msgtype)
    except Exception as first:  # noqa: BLE001 - re-raised below when no trim helps
        if 'size mismatch' not in str(first):
            raise
        for trim in range(1, min(8, len(data) - 4)):
            try:
                return store.deserialize_cdr(data[:-trim], msgtype)
            except Exception:  # noqa: BLE001 - try the next length
                continue
        raise first


def _seconds(stamp: Any) -> float:
    return stamp_seconds(stamp.sec, stamp.nanosec)


def _yaw(q: Any) -> float:
    return yaw_of(q.x, q.y, q.z, q.w)


#: The message types each kind of topic may hold (another type there is ignored and counted).
EXPECTED_TYPES = {
    'odom': ('nav_msgs/msg/Odometry',),
    'cmd_vel': ('geometry_msgs/msg/TwistStamped', 'geometry_msgs/msg/Twist'),
    'joint_states': ('sensor_msgs/msg/JointState',),
    'wheel_commands': ('sensor_msgs/msg/JointState',),
    REFERENCE_PATH_TOPIC: ('nav_msgs/msg/Path',),
    DIAGNOSTICS_TOPIC: ('diagnostic_msgs/msg/DiagnosticArray',),
}


def _header_problem(header: Any) -> Optional[str]:
    """Why a recorded header stamp is not a time (the nodes' stamp check, and its fields)."""
    stamp = header.stamp
    if not 0 <= stamp.nanosec < 1_000_000_000:
        return 'nanosec out of range'
    return stamp_problem(int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec))


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


def _expected(topic: str, kind: str, msgtype: str) -> Optional[str]:
    """Why a message of ``msgtype`` on ``topic`` is not what the topic holds (None: it is)."""
    allowed = EXPECTED_TYPES.get(topic) or EXPECTED_TYPES.get(kind)
    if allowed is None or msgtype in allowed:
        return None
    return f'of type {msgtype}, not {" or ".join(allowed)}'


def _skipped_topics(raw: _RawBag, store: Typestore, failed: Dict[str, str]) -> Dict[str, str]:
    """The topics whose type cannot be decoded, with why."""
    skipped = {topic: f'{msgtype}: {failed[msgtype]}' for topic, msgtype in
               raw.topic_types.items() if msgtype in failed}
    for topic, msgtype in raw.topic_types.items():
        if msgtype not in store.types and topic not in skipped:
            skipped[topic] = f'{msgtype}: unknown message type (no definition in the bag)'
    return skipped


def _undecodable(msgtype: str, store: Typestore, failed: Dict[str, str]) -> Optional[str]:
    if msgtype in failed:
        return f'undecodable ({failed[msgtype]})'
    if msgtype not in store.types:
        return f'undecodable ({msgtype}: no definition in the bag)'
    return None
