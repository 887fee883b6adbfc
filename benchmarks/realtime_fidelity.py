#!/usr/bin/env python3
"""How far a realtime run is from the offline simulator, idle and beside busy processes.

    python benchmarks/realtime_fidelity.py [--seconds 60] [--busy 0 2 8] [--config CONFIG]
                                           [--processes-layout per-node|single]

For each count of busy processes (each a Python loop that never sleeps, started beside the
run and stopped after it), runs ``scripts/run_formation.sh`` realtime for ``--seconds`` of
Example 2 (its own DDS domain) with its report (no figures), then prints per run:

- the robots' odometry rate (the checker's ``state_rate``: mean, slowest robot) against the
  1 / tau of the config;
- the realtime deviation from offline: the largest |D - D_offline| and the largest position
  difference of any follower at the same stamps (analyze's offline comparison) [m];
- the run's exit status and its last line.

The first count is the baseline: every other run is also given as a ratio to it (rate) and
as a multiple of its deviation. Measure on an otherwise idle machine: the busy processes are
the only load this benchmark means. A slow run is a finding here, and the run still exits 0.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Dict, List

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / 'scripts' / 'run_formation.sh'
BUSY = 'while True:\n    pass\n'


def run(config: Path, seconds: float, busy: int, out: Path, domain: int,
        layout: List[str]) -> Dict[str, Any]:
    loops = [subprocess.Popen([sys.executable, '-c', BUSY]) for _ in range(busy)]
    try:
        time.sleep(0.5 if busy else 0.0)
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
        proc = subprocess.run([str(SCRIPT), str(config), '--duration', f'{seconds:g}',
                               '--out', str(out), '--no-plots', *layout], env=env,
                              capture_output=True, text=True, timeout=seconds * 6 + 300)
    finally:
        for loop in loops:
            loop.kill()
            loop.wait()
    last = proc.stdout.strip().splitlines()[-1] if proc.stdout.strip() else ''
    result: Dict[str, Any] = {'busy': busy, 'status': proc.returncode, 'last': last}
    try:
        checker = json.loads((out / 'checker_summary.json').read_text())
        report = json.loads((out / 'report' / 'summary.json').read_text())
    except (OSError, ValueError) as exc:
        result['error'] = str(exc)
        return result
    tau = float(checker['sample_time'])
    rates = {n: r['state_rate'] for n, r in checker['robots'].items()
             if isinstance(r.get('state_rate'), (int, float))}
    followers = {n: r for n, r in report['robots'].items() if n != 'leader'}
    result.update(
        target=1.0 / tau,
        mean_rate=sum(rates.values()) / len(rates) if rates else float('nan'),
        slowest=min(rates, key=lambda n: rates[n]) if rates else '-',
        slowest_rate=min(rates.values()) if rates else float('nan'),
        D_dev=max((r['max_D_deviation_from_offline'] or 0.0) for r in followers.values()),
        pos_dev=max((r['max_position_deviation_from_offline'] or 0.0)
                    for r in followers.values()))
    return result


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--seconds', type=float, default=60.0, help='realtime run length [s]')
    parser.add_argument('--busy', type=int, nargs='+', default=[0, 2, 8],
                        help='busy processes beside each run; the first is the baseline')
    parser.add_argument('--config', type=Path, default=ROOT / 'config' / 'example2_pentagon.yaml')
    parser.add_argument('--layout', choices=('per-node', 'single'), default='per-node',
                        help='one process per node (default) or every node in one process')
    args = parser.parse_args()
    if not (0 < args.seconds <= 3600) or any(b < 0 or b > 64 for b in args.busy):
        parser.error('--seconds in (0, 3600], --busy counts in [0, 64]')
    layout = ['--single-process'] if args.layout == 'single' else []
    print(f'realtime fidelity: {args.config.name}, {args.seconds:g} s per run, layout '
          f'{args.layout}, {os.cpu_count()} cores; busy processes: {args.busy}', flush=True)
    results = []
    with tempfile.TemporaryDirectory(prefix='fidelity_') as tmp:
        for index, busy in enumerate(args.busy):
            result = run(args.config, args.seconds, busy, Path(tmp) / f'run{index}',
                         60 + index, layout)
            results.append(result)
            print(_line(result, results[0]), flush=True)
    return 0 if all(r['status'] == 0 for r in results) else 1


def _line(r: Dict[str, Any], base: Dict[str, Any]) -> str:
    if 'error' in r:
        return f'  busy {r["busy"]}: exit {r["status"]}, no summary ({r["error"]}): {r["last"]}'
    text = (f'  busy {r["busy"]}: odometry {r["mean_rate"]:.1f} Hz mean of {r["target"]:g} '
            f'(slowest {r["slowest"]} {r["slowest_rate"]:.1f} Hz); deviation from offline: '
            f'|D - D_off| <= {r["D_dev"]:.4f} m, position <= {r["pos_dev"]:.4f} m; '
            f'exit {r["status"]}')
    if r is not base and 'error' not in base and base['mean_rate'] > 0:
        text += (f'\n           {r["mean_rate"] / base["mean_rate"]:.2f} of the baseline rate, '
                 f'{r["D_dev"] / max(base["D_dev"], 1e-12):.2f}x its D deviation')
    return text


if __name__ == '__main__':
    sys.exit(main())
