"""The options of ``lockstep_clock`` (``-p NAME:=VALUE``): one table, read by the node as a typed
object (:class:`ClockOptions`). Pure: no ROS import."""
from __future__ import annotations

from dataclasses import dataclass
from typing import List

from formation_control.core.config.schema import Option, option_field, table_of
from formation_control.core.options.shared_options import WAIT_FOR_NODES


@dataclass(frozen=True)
class ClockOptions:
    """What ``lockstep_clock`` was started with, checked (the table below is made from it)."""

    run_duration: float = option_field(
        Option('run_duration', 'double', 0.0,
               "simulated time to run (0: the config's duration)", unit='s', minimum=0.0,
               maximum=1e9))
    wait_for_nodes: List[str] = option_field(WAIT_FOR_NODES)
    nudge_period: float = option_field(
        Option('nudge_period', 'double', 0.25,
               'wall time without progress before the tick is sent again', unit='s',
               minimum=0.01, maximum=60.0))
    start_delay: float = option_field(
        Option('start_delay', 'double', 2.0,
               'wall time between every node being up and t = 0, for the middleware to match '
               'publishers with subscribers', unit='s', minimum=0.0, maximum=60.0))
    start_timeout: float = option_field(
        Option('start_timeout', 'double', 120.0,
               'wall time to wait for every node and subscription before giving up with one line '
               'naming what is missing, exit status 1 (0: wait forever)', unit='s', minimum=0.0,
               maximum=86400.0))


#: The table of ``lockstep_clock``: declare, checks, ``--help`` and docs/reference.md.
TABLE = table_of(ClockOptions)
