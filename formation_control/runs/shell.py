"""``run_formation.sh``'s plan as shell assignments (``eval``-ed by the script): every value
quoted with :func:`shlex.quote`, so that no argument is ever pasted into code."""
from __future__ import annotations

import math
import shlex
from typing import Dict, List, Sequence, Union

from formation_control.runs.plan import finishers, LISTENERS, node_count, RunPlan

Value = Union[str, int, float, Sequence[str]]


def assignments(values: Dict[str, Value]) -> str:
    """``NAME=value`` lines (arrays as ``NAME=(a b ...)``), each value quoted."""
    lines: List[str] = []
    for name, value in values.items():
        assert name.isidentifier() and name.isupper(), name
        if isinstance(value, (list, tuple)):
            lines.append(f'{name}=(' + ' '.join(shlex.quote(str(v)) for v in value) + ')')
        else:
            lines.append(f'{name}={shlex.quote(str(value))}')
    return '\n'.join(lines) + '\n'


def plan_variables(plan: RunPlan) -> Dict[str, Value]:
    """What the script needs of ``plan``: the processes to start and what to wait on."""
    request = plan.request
    values: Dict[str, Value] = {
        'OUT': str(plan.out), 'DURATION': plan.duration_text,
        'DURATION_CEIL': math.ceil(plan.duration), 'TIMEOUT': plan.timeout,
        'STEPPED': int(request.mode.stepped), 'READY_FILE': str(plan.ready_file),
        'LEADER_NAME': plan.leader, 'LEADER_LOG': str(plan.log('virtual_leader')),
        'CLOCK_LOG': str(plan.log('lockstep_clock')), 'CHECKER_LOG': str(plan.log('checker')),
        'FINISHERS': list(finishers(plan)), 'LISTENERS': list(LISTENERS),
        'FOLLOWERS': ','.join(plan.followers), 'NODE_COUNT': node_count(plan),
        'RECORD': int(request.record),
        # 0: no analysis, 1: the report with its figures, 2: without them (--no-plots)
        'ANALYZE': 0 if not request.analyze else 1 if request.plots else 2,
        'LIVE_VIEW': (f'run_formation: live view: ws://127.0.0.1:{request.foxglove} (Foxglove: '
                      'Open connection -> Foxglove WebSocket; layout: foxglove_layout '
                      f'{request.config.name})' if request.foxglove is not None else ''),
        'LAUNCH_NAMES': [launch.name for launch in plan.launches],
        'LAUNCH_EXES': [launch.executable for launch in plan.launches],
    }
    for i, launch in enumerate(plan.launches):
        values[f'LAUNCH_ARGS_{i}'] = list(launch.arguments)
    return values
