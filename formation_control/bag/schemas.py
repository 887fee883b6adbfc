"""ros2msg schema text and RIHS01 hash of a message type, as rosbag2 stores them.

Standard Jazzy types come from the rosbags Jazzy typestore; any other type is loaded from its
``.msg`` file in the ament index (``AMENT_PREFIX_PATH``) the first time it is needed.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Dict, Optional, Tuple

from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

_STORE: Optional[Typestore] = None
_CACHE: Dict[str, Tuple[str, str]] = {}


class UnknownMessageType(LookupError):
    """No definition of the message type could be found."""


def typestore() -> Typestore:
    """The shared Jazzy typestore (extended with types found on disk)."""
    global _STORE
    if _STORE is None:
        _STORE = get_typestore(Stores.ROS2_JAZZY)
    return _STORE


def _msg_file(msgtype: str) -> Optional[Path]:
    package, _, name = msgtype.partition('/msg/')
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        path = Path(prefix) / 'share' / package / 'msg' / f'{name}.msg'
        if prefix and path.is_file():
            return path
    return None


def _register_from_disk(msgtype: str, depth: int = 0) -> None:
    store = typestore()
    path = _msg_file(msgtype)
    if path is None or depth > 20:
        raise UnknownMessageType(msgtype)
    types = get_types_from_msg(path.read_text(), msgtype)
    for _, fields in types.values():
        for _, desc in fields:
            _register_nested(desc, depth)
    store.register(types)


def _register_nested(desc: object, depth: int) -> None:
    """Register the message types a field description refers to."""
    if isinstance(desc, tuple):
        kind, inner = desc[0], desc[1]
        name = getattr(kind, 'name', '')
        if name == 'NAME' and isinstance(inner, str) and inner not in typestore().types:
            _register_from_disk(inner, depth + 1)
        elif name in ('ARRAY', 'SEQUENCE') and isinstance(inner, tuple):
            _register_nested(inner[0], depth)


def definition(msgtype: str) -> Tuple[str, str]:
    """(ros2msg definition text, RIHS01 hash) of ``msgtype`` (``pkg/msg/Name``)."""
    if msgtype in _CACHE:
        return _CACHE[msgtype]
    store = typestore()
    if msgtype not in store.types:
        _register_from_disk(msgtype)
    msgdef, _ = store.generate_msgdef(msgtype, ros_version=2)
    result = (msgdef, store.hash_rihs01(msgtype))
    _CACHE[msgtype] = result
    return result
