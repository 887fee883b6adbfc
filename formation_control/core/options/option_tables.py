"""Every node's option table, by node name: what the argument check and the config validator
accept (:data:`NODE_OPTIONS`) and the option table of docs/reference.md
(:func:`markdown_table`; ``scripts/option_table.py`` writes it, a test keeps the two equal).

Each node's table is a module of this package; pure: no ROS import.
"""
from __future__ import annotations

from typing import Dict, FrozenSet, List, Tuple

from formation_control.core.config.schema import allowed, cell, Option, run_time, shown_default
from formation_control.core.options.checker_options import TABLE as CHECKER
from formation_control.core.options.follower_options import TABLE as FOLLOWER_CONTROLLER
from formation_control.core.options.leader_options import TABLE as VIRTUAL_LEADER
from formation_control.core.options.relay_options import TABLE as LEADER_RELAY
from formation_control.core.options.bridge_options import TABLE as FOXGLOVE_BRIDGE
from formation_control.core.options.clock_options import TABLE as LOCKSTEP_CLOCK
from formation_control.core.options.one_process_options import TABLE as FORMATION
from formation_control.core.options.shared_options import PROCESS
from formation_control.core.options.recorder_options import TABLE as RECORDER
from formation_control.core.options.replay_options import TABLE as REPLAY
from formation_control.core.options.robot_sim_options import TABLE as ROBOT_SIM

#: Every node's table, by node name (the order of docs/reference.md).
TABLES: Dict[str, Tuple[Option, ...]] = {
    'virtual_leader': VIRTUAL_LEADER, 'leader_relay': LEADER_RELAY, 'robot_sim': ROBOT_SIM,
    'follower_controller': FOLLOWER_CONTROLLER, 'checker': CHECKER,
    'lockstep_clock': LOCKSTEP_CLOCK, 'recorder': RECORDER, 'replay': REPLAY,
    'formation': FORMATION, 'foxglove_bridge': FOXGLOVE_BRIDGE}

#: Every node option name (what ``-p NAME:=VALUE`` and a params file's ``/**`` may hold).
NODE_OPTIONS: FrozenSet[str] = frozenset(
    o.name for table in TABLES.values() for o in table + PROCESS)


def _nodes_of(option: Option) -> List[str]:
    return [name for name, options in TABLES.items() if any(o is option for o in options)]


def rows() -> List[Tuple[str, Option]]:
    """(the nodes that declare it, option) per distinct option, in table order; an option
    shared by several nodes (the same :class:`Option`) is one row."""
    out: List[Tuple[str, Option]] = []
    seen: List[Option] = []
    for options in list(TABLES.values()) + [PROCESS]:
        for option in options:
            if any(option is s for s in seen):
                continue
            seen.append(option)
            nodes = _nodes_of(option)
            out.append(('every node process' if not nodes else ', '.join(nodes), option))
    return out


def markdown_table() -> str:
    """The node option table of docs/reference.md (``scripts/option_table.py`` puts it
    there)."""
    lines = ['| node | option | default | values | meaning |', '|---|---|---|---|---|']
    for nodes, option in rows():
        meaning = option.description + run_time(option)
        lines.append(f'| {nodes} | `{option.name}` | {cell(shown_default(option))} | '
                     f'{cell(allowed(option))} | {cell(meaning)} |')
    return '\n'.join(lines) + '\n'
