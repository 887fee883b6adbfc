"""The options of ``foxglove_bridge`` (``-p NAME:=VALUE``): one table, read by the node as a typed
object (:class:`BridgeOptions`). Pure: no ROS import."""
from __future__ import annotations

from dataclasses import dataclass

from formation_control.core.config.schema import Option, option_field, table_of


@dataclass(frozen=True)
class BridgeOptions:
    """What ``foxglove_bridge`` was started with, checked (the table below is made from it)."""

    port: int = option_field(
        Option('port', 'int', 8765, 'WebSocket port (0: any free port)', minimum=0,
               maximum=65535))
    address: str = option_field(
        Option('address', 'string', '127.0.0.1',
               'address to listen on (0.0.0.0: every interface)'))
    topics_regex: str = option_field(
        Option('topics_regex', 'string', '.*', 'forward only the topics matching this regex',
               regex=True))
    discovery_period: float = option_field(
        Option('discovery_period', 'double', 1.0, 'look for new topics this often', unit='s',
               minimum=0.05, maximum=60.0))
    latched_depth: int = option_field(
        Option('latched_depth', 'int', 64,
               'messages kept per transient-local topic (for late clients)', minimum=1,
               maximum=100000))
    message_backlog: int = option_field(
        Option('message_backlog', 'int', 1024,
               'messages queued per slow client before the oldest are dropped', minimum=1,
               maximum=1000000))


#: The table of ``foxglove_bridge``: declare, checks, ``--help`` and docs/reference.md.
TABLE = table_of(BridgeOptions)
