"""The processes of one ``run_formation.sh`` run: which node runs where, with which arguments,
and what the script waits on. Pure: it starts nothing (the script does, with ``ros2 run``)."""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Tuple

from formation_control.runs.request import RunRequest

#: Names of the processes that read every robot's state: stopped after the publishers.
LISTENERS = ('checker', 'recorder')


@dataclass(frozen=True)
class NodeLaunch:
    """One process: its name (its log is ``logs/<name>.log``), the executable of
    ``ros2 run formation_control`` and its ROS arguments after ``--ros-args``."""

    name: str
    executable: str
    arguments: Tuple[str, ...]


@dataclass
class RunPlan:
    """A run as the script carries it out."""

    request: RunRequest
    followers: Tuple[str, ...]
    duration: float                         # [s] of simulated (lockstep) or wall time
    duration_text: str                      # the duration as given (or as the config has it)
    timeout: int                            # [s] of wall time
    out: Path
    launches: List[NodeLaunch] = field(default_factory=list)
    leader: str = ''                        # the process that writes the ready file
    groups: List[str] = field(default_factory=list)   # --processes: followers per process

    @property
    def layout(self) -> str:
        """The layout in words."""
        if self.request.processes > 0:
            return f'ground station + {self.request.processes} robot processes'
        return 'single process' if self.request.single else 'one process per node'

    @property
    def ready_file(self) -> Path:
        """What the leader writes at t = 0."""
        return self.out / 'logs' / 'leader_started.json'

    def log(self, role: str) -> Path:
        """The log of the process that runs ``role`` (one process runs every role there)."""
        return self.out / 'logs' / f'{"formation" if self.request.single else role}.log'


def yaml_str(value: str) -> str:
    """``value`` as a single-quoted YAML string for ``-p NAME:=VALUE`` (rcl reads the value as
    YAML: an unquoted path is cut at " #" and may turn into a number or a bool)."""
    return "'" + value.replace("'", "''") + "'"


def deal(followers: Tuple[str, ...], count: int) -> List[str]:
    """``followers`` dealt round robin to ``count`` processes or hosts, each a comma list
    (fewer entries when there are fewer followers)."""
    groups: Dict[int, List[str]] = {}
    for i, name in enumerate(followers):
        groups.setdefault(i % count, []).append(name)
    return [','.join(groups[i]) for i in sorted(groups)]


def run_info(plan: RunPlan, commit: str, date: str, domain: str) -> str:
    """What was run, for the report (run.json, and recorded with the bag)."""
    request = plan.request
    values = (request.config.name, str(request.config), request.mode.name, plan.layout,
              plan.duration_text, commit, date, ','.join(plan.followers), domain)
    keys = ('config', 'config_path', 'time_mode', 'layout', 'duration', 'commit', 'date',
            'followers', 'ros_domain_id')
    return json.dumps(dict(zip(keys, values)))


def _common(request: RunRequest) -> List[str]:
    out = ['--params-file', str(request.config), '-p', f'time_mode:={request.mode.name}',
           '-p', f'executor:={request.executor}']
    for override in request.overrides:
        out += ['-p', override]
    if request.mode.sim_time:
        out += ['-p', 'use_sim_time:=true']
    return out


def _listeners(request: RunRequest) -> str:
    return '[checker, recorder]' if request.record else '[checker]'


def plan_launches(plan: RunPlan, info: str) -> None:
    """Fill ``plan.launches`` (in start order) and ``plan.leader``."""
    request = plan.request
    common = _common(request)
    summary = ['-p', f'summary_path:={yaml_str(str(plan.out / "checker_summary.json"))}']
    recording = ['-p', f'output:={yaml_str(str(plan.out / "bag"))}',
                 '-p', f'run_info:={yaml_str(info)}'] if request.record else []
    ready = ['-p', f'ready_file:={yaml_str(str(plan.ready_file))}']

    def add(name: str, exe: str, *arguments: str) -> None:
        plan.launches.append(NodeLaunch(name, exe, tuple(common) + arguments))
    if request.single:
        own = summary + ['-p', f'run_duration:={plan.duration_text}', '-p', 'wait_for_graph:=true',
                         '-p', f'wait_for_nodes:={_listeners(request)}'] + ready + recording
        if request.processes > 0 and plan.followers:
            # robot processes first (the ground station, started last, is what the end waits on)
            plan.groups = deal(plan.followers, request.processes)
            for h, group in enumerate(plan.groups):
                add(f'robots{h + 1}', 'formation', '-p', 'host_leader:=false',
                    '-p', 'host_checker:=false', '-p', f'host_followers:={group}')
            own += ['-p', 'host_followers:=none']
        add('formation', 'formation', *own)
    else:
        add('checker', 'checker', *summary)
        if request.record:
            add('recorder', 'recorder', *recording)
        for name in plan.followers:
            add(f'{name}.robot_sim', 'robot_sim', '-r', f'__ns:=/{name}')
            add(f'{name}.follower_controller', 'follower_controller', '-r', f'__ns:=/{name}')
        if request.mode.stepped:
            # t = 0 only once the checker and the recorder listen to every robot
            add('lockstep_clock', 'lockstep_clock', '-p', f'run_duration:={plan.duration_text}',
                '-p', f'wait_for_nodes:={_listeners(request)}')
            add('virtual_leader', 'virtual_leader', *ready)
        else:
            # t = 0 once every robot's nodes, the checker and the recorder are wired up
            add('virtual_leader', 'virtual_leader', '-p', 'wait_for_graph:=true',
                '-p', f'wait_for_nodes:={_listeners(request)}', *ready)
    plan.leader = plan.launches[-1].name
    if request.foxglove is not None:
        add('foxglove_bridge', 'foxglove_bridge', '-p', f'port:={request.foxglove}')


def finishers(plan: RunPlan) -> Tuple[str, ...]:
    """The processes whose clean exit ends a stepped run (the clock has run every step)."""
    if not plan.request.mode.stepped:
        return ()
    return ('formation',) if plan.request.single else ('lockstep_clock',)


def node_count(plan: RunPlan) -> int:
    """How many nodes the run starts (its processes may hold several)."""
    return 2 * len(plan.followers) + 3


def default_out(root: Path, request: RunRequest, stamp: str) -> Path:
    """``runs/<stamp>-<config>-<mode>`` under ``root``."""
    return root / 'runs' / f'{stamp}-{request.config.stem}-{request.mode.name}'


def hint(plan: RunPlan, cores: int) -> Optional[str]:
    """A hint when many followers run as a process per node on few cores."""
    count = len(plan.followers)
    if plan.request.single or count <= 5 * cores:
        return None
    return (f'run_formation: hint: {count} followers as {2 * count + 3} processes on {cores} '
            'cores may not all start in time; --single-process or --processes N run them in '
            'fewer processes')
