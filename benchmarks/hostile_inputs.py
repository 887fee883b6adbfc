"""Hostile input against the offline tools and run_formation.sh, as a hostile user would give
it (the families of benchmarks/hostile_families.py and hostile_bag_families.py): prints, per
tool and per family, how many cases were tried, refused cleanly (exit 2, one line), answered
correctly (exit 0/1, naming what was refused), and how many ended in a traceback, a hang (over
--timeout), a silent answer (exit 0/1 where a refusal was due, or not naming what it left out),
a wrong refusal (exit 2 with more than one line, or another exit code), or over --memory.

    python benchmarks/hostile_inputs.py [--seed S] [--cases N] [--timeout S] [--only FAMILY]

Each case runs in its own process (its peak resident memory read from wait4). Exit status 1
when any case ended badly. Not a test: a report of figures.
"""
from __future__ import annotations

import argparse
import os
import random
import resource
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter, defaultdict
from pathlib import Path
from typing import Dict, Iterator, List, Tuple

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / 'benchmarks'), str(ROOT / 'test'), str(ROOT / 'test' / 'unit'),
                str(ROOT)]

from hostile_bag_families import bag_families  # noqa: E402
from hostile_families import (argument_families, Case, config_families,  # noqa: E402
                              scheduler_families, size_families)

GOOD = ('refused cleanly', 'answered')
BAD = ('traceback', 'hang', 'silent', 'wrong refusal', 'memory')


def _high_water_mb(pid: int) -> float:
    """VmHWM of ``pid`` [MB], 0 once it is gone (wait4's ru_maxrss is not used: a child
    forked from this process inherits this process's own peak)."""
    try:
        with open(f'/proc/{pid}/status') as status:
            for line in status:
                if line.startswith('VmHWM:'):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return 0.0


def _run(case: Case, timeout: float, memory_mb: float) -> Tuple[str, float, float, str]:
    """(outcome, seconds, peak RSS in MB, the first line of stderr)."""
    command = (['bash', *case.args] if case.script
               else [sys.executable, '-m', *case.args])
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    start = time.monotonic()
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        proc = subprocess.Popen(command, stdout=out, stderr=err, env=env, cwd=str(ROOT),
                                start_new_session=True)
        outcome, peak = '', 0.0
        while True:
            peak = max(peak, _high_water_mb(proc.pid))
            pid, status, _ = os.wait4(proc.pid, os.WNOHANG)
            if pid:
                break
            if time.monotonic() - start > timeout:
                os.killpg(proc.pid, signal.SIGKILL)
                pid, status, _ = os.wait4(proc.pid, 0)
                outcome = 'hang'
                break
            time.sleep(0.02)
        seconds = time.monotonic() - start
        try:
            os.killpg(proc.pid, signal.SIGKILL)          # what the case left running
        except ProcessLookupError:
            pass
        out.seek(0)
        err.seek(0)
        stdout = out.read().decode(errors='replace')
        stderr = err.read().decode(errors='replace')
    code = os.waitstatus_to_exitcode(status)
    lines = [line for line in stderr.strip().splitlines() if line.strip()]
    first = lines[0][:160] if lines else ''
    if outcome:
        return outcome, seconds, peak, first
    if 'Traceback' in stderr:
        return 'traceback', seconds, peak, f'{first} ... {lines[-1][:160]}'
    if peak > memory_mb:
        return 'memory', seconds, peak, first
    text = stdout + stderr
    if case.report is not None and case.report.is_file():
        text += case.report.read_text(errors='replace')
    named = all(any(w in text for w in word.split('|')) for word in case.words)
    if code == 2:
        if case.expect == 'answer':
            return 'silent', seconds, peak, first      # refused what it should answer
        one = len(lines) == 1 or (case.script and lines and lines[-1] == lines[0])
        return ('refused cleanly' if one and named else 'wrong refusal'), seconds, peak, first
    if code in (0, 1):
        if case.expect == 'refuse' or (case.expect != 'refuse' and not named):
            return 'silent', seconds, peak, first
        return 'answered', seconds, peak, first
    return 'wrong refusal', seconds, peak, f'exit {code}: {first}'


def _cases(rng: random.Random, folder: Path, per_family: int) -> Iterator[Case]:
    for families in (config_families, size_families, argument_families, scheduler_families,
                     bag_families):
        yield from families(rng, folder, per_family)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--cases', type=int, default=10, help='cases per family and shape')
    parser.add_argument('--timeout', type=float, default=30.0, help='a hang after S [s]')
    parser.add_argument('--memory', type=float, default=1024.0,
                        help='peak resident memory of a case that counts as unbounded [MB]')
    parser.add_argument('--only', default='', help='run only families containing this')
    parser.add_argument('--verbose', action='store_true', help='a line per case')
    parser.add_argument('--keep', metavar='DIR', help='make the cases in DIR and keep them')
    args = parser.parse_args()
    resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
    rng = random.Random(args.seed)
    by_tool: Dict[str, Counter] = defaultdict(Counter)
    by_family: Dict[str, Counter] = defaultdict(Counter)
    bad: List[str] = []
    slowest: Dict[str, float] = defaultdict(float)
    heaviest: Dict[str, float] = defaultdict(float)
    with tempfile.TemporaryDirectory() as scratch:
        tmp = args.keep or scratch
        Path(tmp).mkdir(parents=True, exist_ok=True)
        for case in _cases(rng, Path(tmp), args.cases):
            if args.only and args.only not in case.family:
                continue
            outcome, seconds, peak, first = _run(case, args.timeout, args.memory)
            family = case.family.split(' (')[0]
            by_tool[case.tool][outcome] += 1
            by_family[family][outcome] += 1
            slowest[case.tool] = max(slowest[case.tool], seconds)
            heaviest[case.tool] = max(heaviest[case.tool], peak)
            line = (f'{outcome:15s} {case.tool:16s} {case.family:40s} {seconds:5.1f} s '
                    f'{peak:6.0f} MB  {first}')
            if args.verbose:
                print(line, flush=True)
            if outcome in BAD:
                bad.append(line + f'\n    {" ".join(case.args)[:300]}')
    header = (f'{"":42s} {"cases":>5s} {"refused":>7s} {"answered":>8s} '
              + ' '.join(f'{b:>9s}' for b in ('traceback', 'hang', 'silent', 'wrong', 'memory')))
    for title, table, extra in (('tool', by_tool, True), ('family', by_family, False)):
        print(f'\nper {title}\n' + header + ('   slowest  peak RSS' if extra else ''))
        for name, counts in sorted(table.items()):
            row = (f'{name:42s} {sum(counts.values()):5d} {counts["refused cleanly"]:7d} '
                   f'{counts["answered"]:8d} '
                   + ' '.join(f'{counts[b]:9d}' for b in ('traceback', 'hang', 'silent',
                                                          'wrong refusal', 'memory')))
            if extra:
                row += f'  {slowest[name]:6.1f} s {heaviest[name]:6.0f} MB'
            print(row)
    total = Counter()
    for counts in by_tool.values():
        total.update(counts)
    print(f'\n{sum(total.values())} cases: ' + ', '.join(f'{total[k]} {k}' for k in GOOD + BAD))
    for line in bad:
        print(line)
    return 1 if bad else 0


if __name__ == '__main__':
    sys.exit(main())
