"""Hostile input against the offline tools, as a user would give it: prints, per tool, how many
cases were tried, refused with one clean line (exit 2), taken (exit 0/1, with what was ignored
counted), and how many ended in a traceback or a hang (both must be 0).

    python benchmarks/hostile_inputs.py [--seed S] [--cases N]

Each case runs in its own process under a 60 s timeout. Not a test: a report of figures.
"""
from __future__ import annotations

import argparse
import math
import random
import subprocess
import sys
import tempfile
from collections import Counter
from pathlib import Path
from typing import Callable, Dict, List

import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / 'test'), str(ROOT / 'test' / 'unit')]
EX2 = ROOT / 'config' / 'example2_pentagon.yaml'
HOSTILE_NUMBERS = [math.nan, math.inf, -math.inf, 1e308, -1e308, 0.0, -1.0, 1e-300, 2**31,
                   -2**63, 'abc', '', [1, 2], [[1]], None, True, '1e5', 'x' * 100_000]


def _config_case(rng: random.Random, folder: Path, k: int) -> Path:
    tree = yaml.safe_load(EX2.read_text())
    params = tree['/**']['ros__parameters']
    section = rng.choice(['robot', 'controller', 'trajectory', 'formation', 'feasibility'])
    key = rng.choice(list(params[section]))
    params[section][key] = rng.choice(HOSTILE_NUMBERS)
    path = folder / f'c{k}.yaml'
    path.write_text(yaml.safe_dump(tree, sort_keys=False))
    return path


def _bag_case(rng: random.Random, folder: Path, k: int) -> Path:
    from bag_helpers import simulated_bag
    from test_hostile_bags import odometry_cdr, with_messages
    from formation_control.core.config.parser import load_scenario
    clean = folder / 'clean'
    if not clean.exists():
        simulated_bag(clean, load_scenario(EX2), 1.0, config=EX2)
    extra = []
    for _ in range(rng.randrange(1, 6)):
        topic = rng.choice(['/robot1/odom', '/robot2/odom', '/formation/leader/odom'])
        kind = rng.randrange(4)
        if kind == 0:
            data = bytes(rng.randrange(256) for _ in range(rng.randrange(0, 200)))
        else:
            value = rng.choice([v for v in HOSTILE_NUMBERS if isinstance(v, float)])
            stamp = rng.choice([5 * 10**8, 0, 10**14, 2**62])
            data = odometry_cdr(stamp, x=value if kind == 1 else 1.0,
                                q=(0.0, 0.0, value, 1.0) if kind == 2 else (0, 0, 0, 1.0))
        extra.append((topic, rng.randrange(10**9), data))
    return with_messages(clean, folder / f'b{k}', extra)


def _run(args: List[str]) -> str:
    try:
        done = subprocess.run([sys.executable, '-m', *args], capture_output=True, text=True,
                              timeout=60)
    except subprocess.TimeoutExpired:
        return 'hang'
    if 'Traceback' in done.stderr:
        return 'traceback'
    if done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1:
        return 'refused cleanly'
    if done.returncode in (0, 1):
        return 'taken'
    return f'exit {done.returncode}, {len(done.stderr.splitlines())} lines'


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--cases', type=int, default=20, help='cases per tool')
    args = parser.parse_args()
    rng = random.Random(args.seed)
    tools: Dict[str, Callable[[Path, int], List[str]]] = {
        'check_formation': lambda f, k: ['formation_control.cli.check_formation',
                                         str(_config_case(rng, f, k))],
        'simulate': lambda f, k: ['formation_control.cli.simulate',
                                  str(_config_case(rng, f, k)), '--duration', '0.5',
                                  '--out', str(f / f's{k}')],
        'analyze': lambda f, k: ['formation_control.cli.analyze', str(_bag_case(rng, f, k)),
                                 '--no-plots', '--out', str(f / f'r{k}')],
    }
    results: Dict[str, Counter] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for tool, make in tools.items():
            results[tool] = Counter(_run(make(Path(tmp), k)) for k in range(args.cases))
    print(f'{"tool":16s} {"tried":>6s} {"refused cleanly":>16s} {"taken":>6s} '
          f'{"traceback":>10s} {"hang":>5s} other')
    for tool, counts in results.items():
        other = {k: v for k, v in counts.items()
                 if k not in ('refused cleanly', 'taken', 'traceback', 'hang')}
        print(f'{tool:16s} {sum(counts.values()):6d} {counts["refused cleanly"]:16d} '
              f'{counts["taken"]:6d} {counts["traceback"]:10d} {counts["hang"]:5d} '
              f'{other or ""}')
    return 0 if all(c['traceback'] == 0 and c['hang'] == 0 for c in results.values()) else 1


if __name__ == '__main__':
    sys.exit(main())
