"""The options of ``recorder`` (``-p NAME:=VALUE``): one table, read by the node as a typed
object (:class:`RecorderOptions`). Pure: no ROS import."""
from __future__ import annotations

from dataclasses import dataclass
from typing import List

from formation_control.core.config.schema import Option, option_field, table_of
from formation_control.core.options.shared_options import TIME_MODE


@dataclass(frozen=True)
class RecorderOptions:
    """What ``recorder`` was started with, checked (the table below is made from it)."""

    time_mode: str = option_field(TIME_MODE)
    output: str = option_field(
        Option('output', 'string', '', 'bag directory to create (refused if it exists)',
               required='name the bag directory to create', shown_default='required'))
    topics: List[str] = option_field(
        Option('topics', 'string_array', [],
               'exact topic names to record (overrides regex); default with a params file: '
               'exactly what the formation publishes', shown_default='the formation\'s topics'))
    regex: str = option_field(
        Option('regex', 'string', '',
               'record the topics matching this regex; default without a params file: '
               '/formation/*, /robot*/*, /diagnostics, /clock', regex=True))
    compression: str = option_field(
        Option('compression', 'string', 'zstd', 'chunk compression',
               choices=('zstd', 'lz4', 'none')))
    chunk_size: int = option_field(
        Option('chunk_size', 'int', 1 << 20, 'uncompressed chunk size', unit='bytes', minimum=64,
               maximum=1 << 30))
    max_bag_size: int = option_field(
        Option('max_bag_size', 'int', 0, 'split beyond this size (0: never)', unit='bytes',
               minimum=0, maximum=1 << 40))
    max_bag_duration: float = option_field(
        Option('max_bag_duration', 'double', 0.0, 'split after this long (0: never)', unit='s',
               minimum=0.0, maximum=1e9))
    log_time: str = option_field(
        Option('log_time', 'string', 'auto',
               'the log time of a message: when it was received or its header stamp; auto: the '
               'header stamp in lockstep or under sim time (identical lockstep bags), else '
               'receive',
               choices=('auto', 'receive', 'header')))
    run_info: str = option_field(
        Option('run_info', 'string', '',
               'free text stored with the bag as its custom data formation_control.run '
               '(run_formation.sh puts its run.json there); the recorder also stores the scenario '
               'parameters it was started with'))


#: The table of ``recorder``: declare, checks, ``--help`` and docs/reference.md.
TABLE = table_of(RecorderOptions)
