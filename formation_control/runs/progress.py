"""The run's progress line, every 10 s and at the end: simulated time, real-time factor and the
w_max violation episodes the checker has logged so far."""
from __future__ import annotations

import re
from pathlib import Path
from typing import Optional

_CLOCK_PROGRESS = re.compile(r'progress: t = ([0-9.]+)')
#: what the checker logs at the start of each w_max violation episode
VIOLATION_MARK = 'rad/s > w_max'


def _read(path: Path) -> str:
    try:
        return path.read_text(errors='replace')
    except OSError:
        return ''


def clock_time(clock_log: Path) -> Optional[str]:
    """The simulated time the lockstep clock last reported [s], as it wrote it."""
    found = _CLOCK_PROGRESS.findall(_read(clock_log))
    return found[-1] if found else None


def progress_line(stepped: bool, duration: str, wall: int, clock_log: Path,
                  checker_log: Path, final: bool = False) -> str:
    """One progress line. ``wall`` [s] since t = 0; a stepped run's time is the clock's (its
    duration when ``final``), a realtime run's the wall time."""
    if stepped and final:
        t = duration                                # every step done
    elif stepped:
        reported = clock_time(clock_log)
        if reported is None:
            return 'run_formation: waiting for every node before t = 0'
        t = reported
    else:
        t = f'{wall}.0'
    violations = _read(checker_log).count(VIOLATION_MARK)
    factor = float(t) / max(wall, 1)
    return (f'run_formation: t = {t} / {duration} s (real-time factor {factor:.1f}), '
            f'violations so far: {violations}')
