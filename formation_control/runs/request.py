"""What a user asked ``run_formation.sh`` for: its command line, parsed and checked, with one
line and exit status 2 for anything it cannot run (the script's own messages)."""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Tuple

from formation_control.core.config.parser import known_option, unknown_key_error
from formation_control.core.time_mode import LOCKSTEP, REALTIME, TimeMode

PROG = 'run_formation.sh'
EXECUTORS = ('events', 'single', 'multi')
DEFAULT_FOXGLOVE_PORT = 8765


class RequestError(Exception):
    """A command line ``run_formation.sh`` refuses: the message is the one line it prints."""


@dataclass
class RunRequest:
    """The options of ``run_formation.sh`` (see its ``--help``)."""

    config: Path
    mode: TimeMode = REALTIME
    duration: Optional[float] = None          # [s]; None: the config's
    duration_text: str = ''                   # --duration as given
    out: Optional[Path] = None
    record: bool = True
    analyze: bool = True
    plots: bool = True                        # the report's figures (--no-plots: none)
    timeout: Optional[float] = None           # [s] of wall time; None: max(120, 20 duration)
    processes: int = 0                        # robot processes beside a ground station
    single: bool = False                      # every node in one process
    executor: str = 'events'
    foxglove: Optional[int] = None            # port of the live view
    force: bool = False
    overrides: List[str] = field(default_factory=list)     # -p NAME:=VALUE, in order


def _value(argv: List[str], i: int, need: str) -> str:
    if i + 1 >= len(argv):
        raise RequestError(f'{PROG}: {argv[i]} needs {need}')
    return argv[i + 1]


def positive_seconds(option: str, text: str) -> float:
    """``text`` as a finite number of seconds > 0, else :class:`RequestError`."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise RequestError(f"{PROG}: {option} '{text}': must be a number of seconds > 0")
    return value


def parse(argv: List[str], root: Path) -> RunRequest:
    """The request of ``argv`` (the script's arguments); CONFIG defaults to Example 2 under
    ``root``. Raises :class:`RequestError` with the script's one line."""
    request = RunRequest(config=root / 'config' / 'example2_pentagon.yaml')
    texts: Dict[str, str] = {}
    i = 0
    while i < len(argv):
        arg = argv[i]
        taken = _option(request, argv, i, texts)
        if taken < 0:
            if arg.startswith('-'):
                raise RequestError(f'{PROG}: unknown option {arg} ({PROG} --help lists the '
                                   'options)')
            request.config = Path(arg)
            taken = 0
        i += 1 + taken
    _check(request, texts)
    return request


def _option(request: RunRequest, argv: List[str], i: int, texts: Dict[str, str]) -> int:
    """Apply option ``argv[i]``: how many values it took, -1 when it is not an option."""
    arg = argv[i]
    flags = {'--lockstep': ('mode', LOCKSTEP), '--realtime': ('mode', REALTIME),
             '--no-record': ('record', False), '--no-analyze': ('analyze', False),
             '--no-plots': ('plots', False),
             '--force': ('force', True), '--single-process': ('single', True)}
    if arg in flags:
        setattr(request, *flags[arg])
        return 0
    valued = {'--duration': 'seconds', '--timeout': 'seconds', '--out': 'a directory',
              '--processes': 'a number', '--executor': 'events, single or multi',
              '-p': 'NAME:=VALUE'}
    if arg in valued:
        value = _value(argv, i, valued[arg])
        if arg == '-p':
            request.overrides.append(value)
        elif arg == '--out':
            request.out = Path(value)
        elif arg == '--executor':
            request.executor = value
        else:
            texts[arg] = value
        return 1
    if arg == '--foxglove':
        port = argv[i + 1] if i + 1 < len(argv) else ''
        texts['--foxglove'] = port if port.isdigit() else str(DEFAULT_FOXGLOVE_PORT)
        return 1 if port.isdigit() else 0
    return -1


def _check(request: RunRequest, texts: Dict[str, str]) -> None:
    """The checks of the script, in its order."""
    if not request.config.is_file():
        raise RequestError(f'{PROG}: config {request.config} not found')
    if '--foxglove' in texts:
        request.foxglove = int(texts['--foxglove'])
        if request.foxglove > 65535:
            raise RequestError(f'{PROG}: --foxglove {request.foxglove}: a port number '
                               '(0..65535)')
    processes = texts.get('--processes', '0')
    if not processes.isdigit():
        raise RequestError(f'{PROG}: --processes {processes}: a number of robot processes')
    request.processes = int(processes)
    if request.executor not in EXECUTORS:
        raise RequestError(f'{PROG}: --executor {request.executor}: must be events, single or '
                           'multi')
    if '--duration' in texts:
        request.duration = positive_seconds('--duration', texts['--duration'])
        request.duration_text = texts['--duration']
    if '--timeout' in texts:
        request.timeout = positive_seconds('--timeout', texts['--timeout'])
    request.single = request.single or request.processes > 0
    request.config = Path(os.path.abspath(request.config))
    for override in request.overrides:
        name = override.split(':=', 1)[0]
        if ':=' not in override:
            raise RequestError(f'{PROG}: -p {override}: needs NAME:=VALUE')
        if not known_option(name):
            raise RequestError(f'{PROG}: -p {override}: {unknown_key_error(name, None).rule}')


def wall_timeout(request: RunRequest, duration: float) -> int:
    """The run's wall-time limit [s]: ``--timeout``, else max(120, 20 x the duration),
    rounded up."""
    seconds = request.timeout if request.timeout is not None else max(120, int(20 * duration))
    return int(math.ceil(seconds))


def followers_of(names: Tuple[str, ...]) -> str:
    """The followers as the scripts pass them: a comma list ('' for none)."""
    return ','.join(names)
