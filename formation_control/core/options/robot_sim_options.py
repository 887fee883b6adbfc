"""The options of ``robot_sim`` (``-p NAME:=VALUE``): one table, read by the node as a typed
object (:class:`RobotSimOptions`). Pure: no ROS import."""
from __future__ import annotations

from dataclasses import dataclass

from formation_control.core.config.schema import Option, option_field, table_of
from formation_control.core.options.shared_options import (CMD_VEL_STAMPED, QOS_DEADLINE,
                                                           QOS_LIVELINESS_LEASE, ROBOT_NAME,
                                                           SERIALIZED_PUBLISH, TIME_MODE)


@dataclass(frozen=True)
class RobotSimOptions:
    """What ``robot_sim`` was started with, checked (the table below is made from it)."""

    time_mode: str = option_field(TIME_MODE)
    robot_name: str = option_field(ROBOT_NAME)
    cmd_vel_stamped: bool = option_field(CMD_VEL_STAMPED)
    cmd_vel_source: str = option_field(
        Option('cmd_vel_source', 'string', 'answer',
               'which stamped commands the robot follows: answer = only a command stamped with '
               'one of its own odometry stamps (what follower_controller sends: one command '
               "source, any other publisher's commands are dropped and reported), any = every "
               'publisher (a teleop, a controller stamping with its own clock; realtime only)',
               choices=('answer', 'any')))
    cmd_vel_timeout: float = option_field(
        Option('cmd_vel_timeout', 'double', 0.5,
               'realtime: stop when the last command is older', unit='s', minimum=0.0,
               maximum=3600.0))
    tf_every: int = option_field(
        Option('tf_every', 'int', 1,
               'publish the TF <robot>/odom -> <robot>/base_link every this many steps (1: at '
               'every odometry stamp)', minimum=1, maximum=100000))
    joint_states_every: int = option_field(
        Option('joint_states_every', 'int', 0,
               'publish joint_states and wheel_commands every this many steps; 0: every step up '
               'to 10 followers, every 10th beyond', minimum=0, maximum=100000))
    qos_deadline: float = option_field(QOS_DEADLINE)
    qos_liveliness_lease: float = option_field(QOS_LIVELINESS_LEASE)
    serialized_publish: bool = option_field(SERIALIZED_PUBLISH)


#: The table of ``robot_sim``: declare, checks, ``--help`` and docs/reference.md.
TABLE = table_of(RobotSimOptions)
