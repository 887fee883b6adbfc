"""The options of ``checker`` (``-p NAME:=VALUE``): one table, read by the node as a typed
object (:class:`CheckerOptions`). Pure: no ROS import."""
from __future__ import annotations

from dataclasses import dataclass

from formation_control.core.config.schema import Option, option_field, table_of
from formation_control.core.options.shared_options import (BASE_FRAME, CMD_VEL_STAMPED,
                                                           POSE_SOURCE, QOS_DEADLINE,
                                                           TRANSFORM_TIMEOUT, QOS_LIVELINESS_LEASE,
                                                           TIME_MODE, WORLD_FRAME)


@dataclass(frozen=True)
class CheckerOptions:
    """What ``checker`` was started with, checked (the table below is made from it)."""

    time_mode: str = option_field(TIME_MODE)
    world_frame: str = option_field(WORLD_FRAME)
    pose_source: str = option_field(POSE_SOURCE)
    base_frame: str = option_field(BASE_FRAME)
    transform_timeout: float = option_field(TRANSFORM_TIMEOUT)
    summary_path: str = option_field(
        Option('summary_path', 'string', '', 'JSON summary written at shutdown ("": none)'))
    fail_on_violation: bool = option_field(
        Option('fail_on_violation', 'bool', False,
               'exit status 1 when any w_max violation was seen'))
    diagnostics_period: float = option_field(
        Option('diagnostics_period', 'double', 1.0,
               'period of /diagnostics (one status "checker: <robot>" per robot, OK/WARN/ERROR;'
               ' lockstep: each array as of the steps before its stamp)',
               unit='s', minimum=0.01, maximum=3600.0))
    markers_every: int = option_field(
        Option('markers_every', 'int', 10,
               'publish /formation/markers every this many leader states (0: never)',
               minimum=0, maximum=100000))
    errors_every: int = option_field(
        Option('errors_every', 'int', 10,
               'publish /<robot>/formation_error every this many states of the robot (0: never)',
               minimum=0, maximum=100000))
    cmd_vel_stamped: bool = option_field(CMD_VEL_STAMPED)
    qos_deadline: float = option_field(QOS_DEADLINE)
    qos_liveliness_lease: float = option_field(QOS_LIVELINESS_LEASE)


#: The table of ``checker``: declare, checks, ``--help`` and docs/reference.md.
TABLE = table_of(CheckerOptions)
