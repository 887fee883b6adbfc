"""The options of ``leader_relay`` (``-p NAME:=VALUE``): one table, read by the node as a typed
object (:class:`RelayOptions`). Pure: no ROS import."""
from __future__ import annotations

from dataclasses import dataclass
from typing import List

from formation_control.core.config.schema import Option, option_field, table_of
from formation_control.core.options.shared_options import (QOS_DEADLINE, QOS_LIVELINESS_LEASE,
                                                           TRANSFORM_TIMEOUT, WORLD_FRAME)


@dataclass(frozen=True)
class RelayOptions:
    """What ``leader_relay`` was started with, checked (the table below is made from it)."""

    world_frame: str = option_field(WORLD_FRAME)
    source: str = option_field(
        Option('source', 'string', '',
               "the leader robot's odometry topic (nav_msgs/Odometry, e.g. /tb0/odom); its "
               'frame placed at odom_origin (give source or source_frame)'))
    source_frame: str = option_field(
        Option('source_frame', 'string', '',
               "the leader robot's body frame (e.g. tb0/base_footprint): its pose in "
               'world_frame from /tf and /tf_static (give source or source_frame)'))
    odom_origin: List[float] = option_field(
        Option('odom_origin', 'double_array', [0.0, 0.0, 0.0],
               "source: pose [x, y, yaw] of the odometry's frame in world_frame", unit='m, m, rad',
               length=3))
    transform_timeout: float = option_field(TRANSFORM_TIMEOUT)
    qos_deadline: float = option_field(QOS_DEADLINE)
    qos_liveliness_lease: float = option_field(QOS_LIVELINESS_LEASE)


#: The table of ``leader_relay``: declare, checks, ``--help`` and docs/reference.md.
TABLE = table_of(RelayOptions)
