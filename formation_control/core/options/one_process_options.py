"""The options of ``formation`` (``-p NAME:=VALUE``): one table, read by the node as a typed
object (:class:`OneProcessOptions`). Pure: no ROS import."""
from __future__ import annotations

from dataclasses import dataclass

from formation_control.core.config.schema import Option, option_field, table_of
from formation_control.core.options.shared_options import TIME_MODE


@dataclass(frozen=True)
class OneProcessOptions:
    """What ``formation`` was started with, checked (the table below is made from it)."""

    time_mode: str = option_field(TIME_MODE)
    host_followers: str = option_field(
        Option('host_followers', 'string', 'all',
               'followers whose robot_sim and follower_controller run in this process: all, '
               'none, or comma-separated names (robot1,robot3)'))
    host_leader: bool = option_field(
        Option('host_leader', 'bool', True,
               'run the virtual leader here (and in lockstep the clock)'))
    host_checker: bool = option_field(
        Option('host_checker', 'bool', True, 'run the checker here'))
    output: str = option_field(
        Option('output', 'string', '', 'record a bag here: the recorder runs in this process '
               '("": no recorder)'))
    threads: int = option_field(
        Option('threads', 'int', 0, 'threads of the multi-threaded executor (0: one per core)',
               minimum=0, maximum=256))


#: The table of ``formation``: declare, checks, ``--help`` and docs/reference.md.
TABLE = table_of(OneProcessOptions)
