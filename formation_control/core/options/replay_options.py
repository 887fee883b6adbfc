"""The options of ``replay`` (``-p NAME:=VALUE``): one table, read by the node as a typed
object (:class:`ReplayOptions`). Pure: no ROS import."""
from __future__ import annotations

from dataclasses import dataclass

from formation_control.core.config.schema import Option, option_field, table_of
from formation_control.core.options.shared_options import QOS_DEADLINE, QOS_LIVELINESS_LEASE


@dataclass(frozen=True)
class ReplayOptions:
    """What ``replay`` was started with, checked (the table below is made from it)."""

    bag: str = option_field(
        Option('bag', 'string', '', 'bag directory or .mcap file to replay',
               required='name the bag to replay', shown_default='required'))
    rate: float = option_field(
        Option('rate', 'double', 1.0, 'playback speed factor', minimum=0.001, maximum=1e6))
    publish_clock: bool = option_field(
        Option('publish_clock', 'bool', False, "also publish /clock at the messages' log times"))
    topics_regex: str = option_field(
        Option('topics_regex', 'string', '.*', 'replay only the topics matching this regex',
               regex=True))
    start_delay: float = option_field(
        Option('start_delay', 'double', 1.0,
               'wall time to wait for subscribers before the first message', unit='s',
               minimum=0.0, maximum=3600.0))
    wait_for_subscribers: bool = option_field(
        Option('wait_for_subscribers', 'bool', False,
               'also wait until every replayed topic has a subscriber before the first message'))
    qos_deadline: float = option_field(QOS_DEADLINE)
    qos_liveliness_lease: float = option_field(QOS_LIVELINESS_LEASE)


#: The table of ``replay``: declare, checks, ``--help`` and docs/reference.md.
TABLE = table_of(ReplayOptions)
