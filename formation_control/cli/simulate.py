"""``simulate CONFIG [--duration S] [--out DIR] [-p NAME:=VALUE ...]``: the offline simulator
(the exact discrete step).

Writes DIR/trajectory.csv (one row per robot per step: state at t_k and the command issued at
t_k; ``*_cmd`` before the wheel clamp, ``v, omega`` applied; wheel speeds are those the command
asks for, so saturation shows as |wheel| > max_wheel_speed; theta is the continuous heading) and
DIR/summary.json (per robot: maxima, w_max violations, wheel saturation, bounds, settle times;
with two or more followers, the closest approach of every pair and each episode below 2 r of
``safety.robot_radius``).
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any, Dict, List, Optional


from formation_control.core.config.errors import ParameterError
from formation_control.core.config.json_ready import json_ready
from formation_control.cli.common import (OVERRIDE_HELP, ProgressBar, check_out_dir, fail,
                                          load_or_exit)
from formation_control.core.control.separation import pairwise_left_out
from formation_control.core.simulation.simulator import COLUMNS, SimResult, simulate

CSV_HEADER = ('t,robot,x,y,theta,v_cmd,omega_cmd,v,omega,D,e_theta,wheel_right,wheel_left')


def write_csv(result: SimResult, path: Path) -> int:
    """Write the history as CSV (rows ordered by time, then robot); returns the row count."""
    cols = [COLUMNS.index(c) for c in CSV_HEADER.split(',')[2:]]
    rows, robots = result.history.shape[:2]
    data = result.history[:, :, cols]
    with path.open('w') as out:
        out.write(CSV_HEADER + '\n')
        for k in range(rows):
            t = f'{result.t[k]:.10g}'
            for i in range(robots):
                values = ','.join(f'{v:.15g}' for v in data[k, i])
                out.write(f'{t},{result.names[i]},{values}\n')
    return int(rows * robots)


def _rearmed(name: str, s: Dict[str, Any]) -> str:
    """One robot's re-armed promise in a few words."""
    settle, held = s.get('T_D_rearmed'), s.get('D_rearmed_held')
    if settle is None:
        return f'{name} never (b_D out of reach)'
    what = {'yes': 'held', 'no': 'BROKEN'}.get(held or '', 'not reached in the run')
    return f'{name} from {settle:.2f} s: {what}'


#: Most robots named one by one on the re-armed line; beyond it the line counts them.
NAMED_ROBOTS = 12


def _rearmed_line(robots: Dict[str, Dict[str, Any]]) -> str:
    """Every robot's re-armed promise, or with many robots the count of each verdict and the
    robots whose promise broke (the first NAMED_ROBOTS)."""
    words = {name: _rearmed(name, s) for name, s in robots.items()}
    if len(words) <= NAMED_ROBOTS:
        return ', '.join(words.values())
    counts: Dict[str, int] = {}
    for text in words.values():
        verdict = text.rsplit(': ', 1)[-1] if ': ' in text else 'never (b_D out of reach)'
        counts[verdict] = counts.get(verdict, 0) + 1
    broken = [w for w in words.values() if w.endswith('BROKEN')][:NAMED_ROBOTS]
    return (f'{len(words)} robots: ' + ', '.join(f'{n} {v}' for v, n in counts.items())
            + (f'; {", ".join(broken)}' if broken else ''))


def main(argv: Optional[List[str]] = None) -> int:
    parser = argparse.ArgumentParser(prog='simulate', description=__doc__.split('\n\n')[0])
    parser.add_argument('config', help='ROS 2 params file (config/*.yaml)')
    parser.add_argument('--duration', type=float, help='simulated time [s] (default: config)')
    parser.add_argument('--out', default='sim_out', help='output directory (default: sim_out)')
    parser.add_argument('-p', dest='overrides', action='append', default=[],
                        metavar='NAME:=VALUE', help=OVERRIDE_HELP)
    args = parser.parse_args(argv)
    scenario = load_or_exit('simulate', args.config, args.overrides)
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        fail('simulate', f'--duration {args.duration}: must be a finite number > 0')
    out = Path(args.out)
    check_out_dir('simulate', out, ('trajectory.csv', 'summary.json'))
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        fail('simulate', f'cannot create {out}: {exc.strerror}')
    try:
        result = simulate(scenario, args.duration, progress=ProgressBar('simulate'))
    except ParameterError as exc:
        fail('simulate', str(exc))
    rows = write_csv(result, out / 'trajectory.csv')
    summary: Dict[str, Any] = {
        'config': str(args.config), 'duration': float(result.t[-1]), 'sample_time': result.tau,
        'steps': len(result.t) - 1, 'robots': result.summary()}
    left_out = pairwise_left_out(len(result.names) - 1)
    separation = result.separation() if len(result.names) > 2 and not left_out else None
    if separation is not None:
        summary['safety_enabled'] = result.safety_enabled
        summary['separation'] = separation.to_dict()
    elif left_out:
        summary['separation'] = {'left_out': left_out}
    (out / 'summary.json').write_text(json.dumps(json_ready(summary), indent=2) + '\n')
    worst = [name for name, s in summary['robots'].items() if s['omega_violation_steps']]
    print(f'simulate: {len(result.t) - 1} steps of {result.tau} s, {len(result.names)} robots, '
          f'{rows} rows -> {out / "trajectory.csv"}, {out / "summary.json"}')
    if worst:
        for name in worst:
            s = summary['robots'][name]
            print(f'simulate: {name} exceeds w_max = {s["omega_max"]} rad/s in '
                  f'{s["omega_violation_steps"]} steps '
                  f'({s["omega_violation_episodes"]} episodes), '
                  f'first at t = {s["first_omega_violation_time"]} s, '
                  f'max |omega_cmd| = {s["max_abs_omega_cmd"]:.3f} rad/s')
    else:
        print('simulate: no robot exceeds w_max')
    print(f'simulate: law: {scenario.controller.law()}')
    print('simulate: D <= b_D re-armed (from the last instant outside (5)): '
          + _rearmed_line(summary['robots']))
    if left_out:
        print(f'simulate: {left_out}')
    if separation is not None:
        print(f'simulate: {separation.line()}'
              + (' (collision avoidance on)' if result.safety_enabled else ''))
        for pair in separation.pairs:
            for e in pair.episodes:
                print(f'simulate: {pair.a} and {pair.b} closer than 2 r from t = {e.start:.2f} '
                      f'to {e.end:.2f} s (closest {e.minimum:.3f} m at t = {e.time:.2f} s)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
