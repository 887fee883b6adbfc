"""``sweep CONFIG --vary NAME=LO..HI [--vary ...] --samples N --seed S --out DIR``: Monte Carlo
sweeps of the paper's conditions and bounds over many scenarios.

Each of the N scenarios takes the config with every varied parameter drawn uniformly from its
range (reproducible from the seed: sample i of seed S is the same in any sweep), optionally with
random follower starts; it is checked by the same validator and feasibility planner as
``check_formation`` (a refused sample is a row with its reason) and simulated by the compiled
kernel of ``simulate``, statistics only. Writes DIR/results.csv (a row per scenario), DIR/report.md
with its figures, DIR/summary.json and, for every scenario that passes every condition and
still breaks a bound after its settle time or exceeds w_max, a config in DIR/counterexamples/
that ``simulate`` reproduces. Runs on a local process pool (``--workers``, default: the cores)
or on an existing Dask distributed cluster (``--scheduler tcp://HOST:PORT``), with the same
results.csv either way.

Exit codes: 0 done (counterexamples are findings, not errors); 1 the run failed (a worker, the
cluster, or writing the results: a full disk); 2 bad input, nothing run (config, option,
existing non-empty --out, a scheduler that does not answer), or every sample refused (the
table is still written); 130 Ctrl-C.
"""
from __future__ import annotations

import argparse
import math
import shlex
import sys
from collections import Counter
from pathlib import Path
from typing import Any, Dict, List, Optional

from formation_control.cli.common import (EXIT_BAD_INPUT, OVERRIDE_HELP, fail, path_problem,
                                          load_params_or_exit)
from formation_control.core.config.parser import scenario_from_parameters
from formation_control.core.config.errors import ParameterError, shortened
from formation_control.core.config.json_ready import json_ready, write_json
from formation_control.sweep import figures, findings, table
from formation_control.sweep.evaluate import INVALID, PASS, SweepRow, SweepSpec
from formation_control.sweep.executors import SweepRunError, run
from formation_control.sweep.space import check_ranges, parse_vary

PROG = 'sweep'
#: A row takes about 1.2 kB until the table is written: 2 million rows are 2.4 GB.
MAX_SAMPLES = 2_000_000
MAX_WORKERS = 1024
MAX_POSE_RADIUS = 1e6


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=PROG, formatter_class=argparse.RawDescriptionHelpFormatter,
        description='Monte Carlo sweeps of the paper\'s conditions and bounds: N scenarios of '
        'one config,\neach varied parameter drawn uniformly from its range, checked as '
        'check_formation\nchecks and simulated as simulate does; writes OUT/results.csv, '
        'report.md with figures,\nsummary.json and OUT/counterexamples/*.yaml.',
        epilog='example:\n  sweep config/example2_pentagon.yaml --vary controller.eta_v=1..12 '
        '--vary formation.radius=0.5..3 \\\n        --samples 48 --seed 1 --duration 40 '
        '--out runs/sweep48\n\nexit codes: 0 done (counterexamples are findings); 1 a worker, '
        'the cluster or writing the results failed;\n2 bad input, nothing run, or every sample '
        'refused; 130 Ctrl-C')
    parser.add_argument('config', help='ROS 2 params file (config/*.yaml)')
    parser.add_argument('--vary', action='append', required=True, metavar='NAME=LO..HI',
                        help='a numeric scenario parameter and its range (e.g. '
                        'controller.eta_v=1.0..12.0); repeatable')
    parser.add_argument('--samples', type=int, required=True, help='scenarios to run')
    parser.add_argument('--seed', type=int, default=0, help='random seed (default 0)')
    parser.add_argument('--duration', type=float,
                        help='simulated time of every scenario [s] (default: the config)')
    parser.add_argument('--random-initial-poses', type=float, metavar='RADIUS',
                        help='start each follower uniformly within RADIUS [m] of its slot at '
                        't = 0, with a uniform heading (default: the config\'s starts)')
    parser.add_argument('--out', required=True, help='output directory (new or empty)')
    where = parser.add_mutually_exclusive_group()
    where.add_argument('--workers', type=int,
                       help='local worker processes (default: the cores)')
    where.add_argument('--scheduler', metavar='tcp://HOST:PORT',
                       help='run on this existing Dask distributed scheduler')
    parser.add_argument('-p', dest='overrides', action='append', default=[],
                        metavar='NAME:=VALUE', help=OVERRIDE_HELP)
    return parser


def _checked_args(args: argparse.Namespace) -> None:
    """Refuse numbers out of range, in one line each."""
    if not 1 <= args.samples <= MAX_SAMPLES:
        fail(PROG, f'--samples {args.samples}: must be in [1, {MAX_SAMPLES}]')
    if not 0 <= args.seed < 2**63:
        fail(PROG, f'--seed {args.seed}: must be in [0, 2^63)')
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        fail(PROG, f'--duration {args.duration}: must be a finite number > 0')
    radius = args.random_initial_poses
    if radius is not None and not (math.isfinite(radius) and 0 <= radius <= MAX_POSE_RADIUS):
        fail(PROG, f'--random-initial-poses {radius}: must be in [0, {MAX_POSE_RADIUS:g}] m')
    if args.workers is not None and not 1 <= args.workers <= MAX_WORKERS:
        fail(PROG, f'--workers {args.workers}: must be in [1, {MAX_WORKERS}]')
    if args.scheduler is not None and '://' not in args.scheduler:
        fail(PROG, f'--scheduler {args.scheduler!r}: must be an address such as '
             'tcp://HOST:PORT')


def _spec(args: argparse.Namespace) -> SweepSpec:
    """The sweep's shared part, from the arguments and the config (exit 2 on bad input)."""
    try:
        ranges = tuple(parse_vary(text) for text in args.vary)
        check_ranges(ranges)
    except ParameterError as exc:
        fail(PROG, f'--vary: {exc}' if exc.name != '--vary' else str(exc))
    base = load_params_or_exit(PROG, args.config, args.overrides)
    given = dict(base)
    if args.duration is not None:
        given['duration'] = args.duration
    try:
        scenario = scenario_from_parameters(given)
    except ParameterError as exc:
        fail(PROG, f'invalid config {args.config}: {exc}')
    return SweepSpec(base, ranges, args.seed, args.duration, args.random_initial_poses,
                     len(scenario.follower_names))


def _out_dir(text: str) -> Path:
    """``--out`` created (or empty), before any work."""
    out = Path(text)
    why = path_problem(out)
    if why is not None:
        fail(PROG, f'--out {shortened(text)}: {why}')
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        fail(PROG, f'--out {text}: exists and is not an empty directory: choose a new one')
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / '.write-test'
        probe.write_text('')
        probe.unlink()
    except OSError as exc:
        fail(PROG, f'--out {text}: cannot write there ({exc.strerror or exc})')
    return out


def _summary(rows: List[SweepRow], found: List[findings.Counterexample],
             run_info: Dict[str, Any]) -> Dict[str, Any]:
    verdicts = Counter(r.verdicts.overall for r in rows)
    return {'scenarios': len(rows), 'verdicts': dict(sorted(verdicts.items())),
            'counterexamples': [{'sample': c.row.sample, 'broken': list(c.broken)}
                                for c in found], **run_info}


def _write(spec: SweepSpec, args: argparse.Namespace, out: Path, rows: List[SweepRow],
           run_info: Dict[str, Any], argv: List[str]) -> List[findings.Counterexample]:
    table.write(out / 'results.csv', spec.ranges, rows)
    found = findings.counterexamples(rows)
    written = findings.write_counterexamples(spec, found, args.config, out)
    names = figures.save_all(spec.ranges, rows, out)
    command = 'sweep ' + ' '.join(shlex.quote(a) for a in argv)
    (out / 'report.md').write_text(findings.render(spec, rows, found, written, args.config,
                                                   command, run_info, names))
    write_json(out / 'summary.json', json_ready(_summary(rows, found, run_info)))
    return found


def main(argv: Optional[List[str]] = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    args = _parser().parse_args(argv)
    _checked_args(args)
    spec = _spec(args)
    out = _out_dir(args.out)
    try:
        rows, run_info = run(spec, args.samples, args.workers, args.scheduler,
                             lambda line: print(line, file=sys.stderr, flush=True))
    except SweepRunError as exc:
        fail(PROG, str(exc), exc.code)
    except KeyboardInterrupt:
        print(f'{PROG}: interrupted; nothing written to {out}', file=sys.stderr)
        return 130
    robot_steps = sum(r.measured.robot_steps for r in rows if r.measured is not None)
    run_info.update(robot_steps=robot_steps,
                    rate=robot_steps / max(run_info['seconds'], 1e-9))
    try:
        found = _write(spec, args, out, rows, run_info, argv)
    except OSError as exc:          # a full disk, a folder removed under the run
        fail(PROG, f'cannot write the results to {out}: {exc.strerror or exc}', 1)
    verdicts = Counter(r.verdicts.overall for r in rows)
    print(f'{PROG}: {len(rows)} scenarios ({verdicts["PASS"]} PASS, {verdicts["FAIL"]} FAIL, '
          f'{verdicts[INVALID]} refused) on {run_info["where"]} in {run_info["seconds"]:.1f} s, '
          f'{run_info["rate"]:.3g} robot-steps/s -> {out / "results.csv"}, {out / "report.md"}')
    if found:
        kinds = Counter(k for c in found for k in c.broken)
        print(f'{PROG}: {len(found)} counterexamples (every condition passes, yet '
              + ', '.join(f'{k} broken in {n}' for k, n in sorted(kinds.items()))
              + f') -> {out / "counterexamples"}')
    else:
        passed = [r.measured for r in rows if r.verdicts.overall == PASS and r.measured]
        decided = sum(1 for m in passed if m.D_bound_held)
        rearmed = sum(1 for m in passed if m.D_rearmed_held)
        print(f'{PROG}: no counterexample: the {len(passed)} scenarios that pass every '
              f'condition kept w_max, and b_D where it was decided within the duration '
              f'(after T_D: {decided} of them; after T_D_rearmed: {rearmed})')
    if verdicts[INVALID] == len(rows):
        reason = Counter(r.reason for r in rows).most_common(1)[0][0]
        fail(PROG, f'every sample was refused, e.g. {reason}', EXIT_BAD_INPUT)
    return 0


if __name__ == '__main__':
    sys.exit(main())
