"""The options of ``virtual_leader`` (``-p NAME:=VALUE``): one table, read by the node as a typed
object (:class:`LeaderOptions`). Pure: no ROS import."""
from __future__ import annotations

from dataclasses import dataclass
from typing import List

from formation_control.core.config.schema import Option, option_field, table_of
from formation_control.core.options.shared_options import (QOS_DEADLINE, QOS_LIVELINESS_LEASE,
                                                           RATE_LIMIT, SERIALIZED_PUBLISH,
                                                           TIME_MODE, WAIT_FOR_NODES, WORLD_FRAME)


@dataclass(frozen=True)
class LeaderOptions:
    """What ``virtual_leader`` was started with, checked (the table below is made from it)."""

    time_mode: str = option_field(TIME_MODE)
    world_frame: str = option_field(WORLD_FRAME)
    path_points: int = option_field(
        Option('path_points', 'int', 400, 'poses in the published /formation/reference_path',
               minimum=2, maximum=100000))
    theta_d_rate_limit: str = option_field(RATE_LIMIT)
    wait_for_graph: bool = option_field(
        Option('wait_for_graph', 'bool', False,
               "realtime: start (t = 0) only when every follower's controller and robot_sim and "
               'every node of wait_for_nodes are subscribed'))
    wait_for_nodes: List[str] = option_field(WAIT_FOR_NODES)
    start_delay: float = option_field(
        Option('start_delay', 'double', 2.0,
               'realtime, with wait_for_graph: wall time between the graph being complete and '
               't = 0 (DDS matching lags behind the graph)', unit='s', minimum=0.0, maximum=60.0))
    ready_file: str = option_field(
        Option('ready_file', 'string', '',
               'a file written at t = 0: JSON with t0_stamp_ns, wall_time, time_mode; what '
               'run_formation.sh and netns_formation.sh wait for ("": none)'))
    goal_range: float = option_field(
        Option('goal_range', 'double', 100.0,
               'trajectory.type goals: a goal received on /formation/goal_pose or '
               '/formation/goal_path farther than this from the leader is refused', unit='m',
               minimum=0.0, maximum=1e6))
    qos_deadline: float = option_field(QOS_DEADLINE)
    qos_liveliness_lease: float = option_field(QOS_LIVELINESS_LEASE)
    serialized_publish: bool = option_field(SERIALIZED_PUBLISH)


#: The table of ``virtual_leader``: declare, checks, ``--help`` and docs/reference.md.
TABLE = table_of(LeaderOptions)
