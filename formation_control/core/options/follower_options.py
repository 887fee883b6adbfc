"""The options of ``follower_controller`` (``-p NAME:=VALUE``): one table, read by the node as a
typed object (:class:`FollowerOptions`). Pure: no ROS import."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import List, Optional

from formation_control.core.config.schema import Option, option_field, table_of
from formation_control.core.options.shared_options import (BASE_FRAME, CMD_VEL_STAMPED,
                                                           POSE_SOURCE, QOS_DEADLINE,
                                                           TRANSFORM_TIMEOUT, QOS_LIVELINESS_LEASE,
                                                           RATE_LIMIT, ROBOT_NAME,
                                                           SERIALIZED_PUBLISH, TIME_MODE,
                                                           WORLD_FRAME)


@dataclass(frozen=True)
class FollowerOptions:
    """What ``follower_controller`` was started with, checked (the table below is made from it)."""

    time_mode: str = option_field(TIME_MODE)
    world_frame: str = option_field(WORLD_FRAME)
    robot_name: str = option_field(ROBOT_NAME)
    cmd_vel_stamped: bool = option_field(CMD_VEL_STAMPED)
    enable_stamped_cmd_vel: Optional[bool] = option_field(
        Option('enable_stamped_cmd_vel', 'bool', None,
               "nav2's name for cmd_vel_stamped (wins when given)", shown_default='unset'))
    odom_origin: List[float] = option_field(
        Option('odom_origin', 'double_array', [0.0, 0.0, 0.0],
               "pose [x, y, yaw] of the robot's odom frame in the formation's world frame: its "
               'odometry is in that frame (a robot the formation did not start; robot_sim: '
               '[0, 0, 0])', unit='m, m, rad', length=3))
    pose_source: str = option_field(POSE_SOURCE)
    base_frame: str = option_field(BASE_FRAME)
    transform_timeout: float = option_field(TRANSFORM_TIMEOUT)
    leader_timeout: float = option_field(
        Option('leader_timeout', 'double', 0.5,
               'realtime: command zero when the leader pose is older', unit='s', minimum=0.0,
               maximum=3600.0))
    theta_d_rate_limit: str = option_field(RATE_LIMIT)
    slot_radius: Optional[float] = option_field(
        Option('slot_radius', 'double', None, 'slot distance R_f from the leader (35)', unit='m',
               minimum=0.0, maximum=1e6, shown_default='from the config', dynamic=True))
    slot_angle: Optional[float] = option_field(
        Option('slot_angle', 'double', None, 'slot angle alpha_i (35)', unit='rad',
               minimum=-4.0 * math.pi, maximum=4.0 * math.pi, shown_default='from the config',
               dynamic=True))
    slot_offset: Optional[List[float]] = option_field(
        Option('slot_offset', 'double_array', None,
               'slot as [x, y] in the leader frame; overrides slot_radius and slot_angle',
               unit='m', length=2, shown_default='unset', dynamic=True))
    qos_deadline: float = option_field(QOS_DEADLINE)
    qos_liveliness_lease: float = option_field(QOS_LIVELINESS_LEASE)
    serialized_publish: bool = option_field(SERIALIZED_PUBLISH)


#: The table of ``follower_controller``: declare, checks, ``--help`` and docs/reference.md.
TABLE = table_of(FollowerOptions)
