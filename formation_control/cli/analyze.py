"""``analyze BAG [--config CONFIG] [--out DIR]``: a recorded run's metrics, report and figures.

The config comes from ``--config`` or, without it, from the bag (the recorder stores the
scenario it ran with); a ``--config`` that cannot be the bag's (other followers, another sample
time, another reference path than the one recorded) is refused. Without either, D, e_theta,
the bounds and the offline comparison are left out, and a line says so.

Reads a rosbag2 MCAP bag directory (or a lone ``.mcap``), computes per-robot metrics (max |v|,
max |omega_cmd|, every w_max violation with time and place, wheel saturation, and with the
config: D and e_theta against the bounds b_D, b_e_theta, time to enter and stay within them,
final formation error, deviation from the offline simulator) and writes ``DIR/summary.json``,
``DIR/report.md`` and the figures (PNG). A truncated bag is analysed up to its last complete
chunk and reported as such. ``--baseline OTHER_BAG`` compares the formation error D with another
run of the same config (e.g. the same formation without packet loss): after settling,
|D - D_baseline| must stay within ``--factor`` (default 2) times b_D for every follower. Exit code
0 on success, 1 when the run left that band, 2 when a bag or the config is unreadable. No ROS
graph is needed.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any, Dict, List, Optional, Tuple

from formation_control.cli.common import (check_out_dir, fail, load_or_exit, path_problem,
                                          ProgressBar)
from formation_control.core.config.errors import shortened
from formation_control.core.topics import MARKERS_TOPIC

if TYPE_CHECKING:
    from formation_control.analysis.compare import Comparison
    from formation_control.analysis.metrics import Analysis
    from formation_control.bag.reader import Bag
    from formation_control.core.config.scenario import Scenario

PROG = 'analyze'


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.split('\n\n')[0],
                                     epilog='Exit codes: 0 ok, 1 outside the --baseline band, '
                                     '2 unreadable bag or config, or a config that does not '
                                     'match the bag.')
    parser.add_argument('bag', help='bag directory (metadata.yaml + *.mcap) or a .mcap file')
    parser.add_argument('--config', help='the params file the run used (default: the one '
                        'recorded in the bag); refused when it does not match the bag, or '
                        'differs from the recorded one in any parameter but duration')
    parser.add_argument('--override-recorded-config', action='store_true',
                        help='analyse with --config although it differs from the config '
                        'recorded with the run (what-if: other bounds, another w_max); the '
                        'report names every difference')
    parser.add_argument('--out', help='output directory (default: <bag>_report)')
    parser.add_argument('--no-plots', action='store_true', help='metrics and report only')
    parser.add_argument('--no-offline', action='store_true',
                        help='skip the offline-simulator comparison')
    parser.add_argument('--baseline', metavar='BAG',
                        help='compare D with this run of the same config (with the config from '
                        '--config or recorded in the bag)')
    parser.add_argument('--factor', type=float, default=2.0,
                        help='with --baseline: allowed |D - D_baseline| in units of b_D '
                        '(default 2)')
    parser.add_argument('--pose-source', choices=('odom', 'tf'), default='odom',
                        help="tf: place each follower through the recorded /tf and "
                        "/tf_static as the nodes' pose_source:=tf does (default odom: its "
                        'odometry is in the world frame)')
    parser.add_argument('--world-frame', default='world', metavar='FRAME',
                        help="with --pose-source tf: the nodes' world_frame (default world)")
    parser.add_argument('--base-frame', default='{robot}/base_link', metavar='FRAME',
                        help="with --pose-source tf: the nodes' base_frame (default "
                        '{robot}/base_link)')
    parser.add_argument('--transform-timeout', type=float, default=0.5, metavar='S',
                        help="with --pose-source tf: the nodes' transform_timeout (default "
                        '0.5 s)')
    parser.add_argument('--settle', type=float,
                        help='with --baseline: compare from this time [s after t = 0] '
                        '(default: per robot, when the offline simulation enters b_D)')
    return parser


def main(argv: Optional[List[str]] = None) -> int:
    args = _arguments(argv)
    scenario = load_or_exit(PROG, args.config) if args.config else None
    out = _checked_paths(args)
    # imported here so that --help stays fast
    from formation_control.analysis.metrics import analyze_bag
    from formation_control.analysis.provenance import config_mismatch, run_description
    from formation_control.analysis.report import ReportContext, render_markdown
    bag, base_bag = _read_bags(args)
    context = ReportContext(run=run_description(bag))
    _ignored(bag, context.warnings)
    scenario, context.config = _resolve_config(args, bag, scenario, context.warnings)
    _replanned(bag, context.warnings)
    context.slow = _slow(bag, scenario)
    if args.baseline and scenario is None:
        fail(PROG, '--baseline needs a config (D and b_D come from the scenario): give '
             '--config CONFIG')
    if base_bag is not None and scenario is not None:
        why = config_mismatch(base_bag, scenario)
        if why:
            fail(PROG, f'the baseline {args.baseline} is not a run of this config: {why}')
    from formation_control.core.config.errors import ParameterError
    try:
        analysis = analyze_bag(bag, scenario, compare_offline=not args.no_offline)
    except ParameterError as exc:
        fail(PROG, str(exc))
    _pairwise(analysis, context.warnings)
    _reproduced(args, analysis, context.run, context.warnings)
    if scenario is not None:
        from formation_control.core.reference.feasibility import check_scenario
        context.feasibility = check_scenario(scenario)
    context.checker = _checker_summary(Path(args.bag))
    try:
        out.mkdir(parents=True, exist_ok=True)
        figures = _figures(args, bag, analysis, out) if not args.no_plots and bag.robots else []
    except OSError as exc:
        fail(PROG, f'--out {out}: cannot write there ({exc.strerror or exc})')
    summary = analysis.to_dict()
    summary['figures'] = figures
    summary['config'] = context.config
    summary['run'] = context.run
    summary['warnings'] = context.warnings
    comparison = None
    if base_bag is not None:
        from formation_control.analysis.compare import compare_runs
        baseline = analyze_bag(base_bag, scenario, compare_offline=not args.no_offline)
        comparison = compare_runs(analysis, baseline, args.factor, args.settle)
        summary['comparison'] = comparison.to_dict()
    from formation_control.core.config.json_ready import json_ready
    try:
        (out / 'summary.json').write_text(json.dumps(json_ready(summary), indent=2,
                                                     allow_nan=False) + '\n')
        (out / 'report.md').write_text(render_markdown(analysis, figures, comparison, context))
    except OSError as exc:
        fail(PROG, f'--out {out}: cannot write there ({exc.strerror or exc})', 1)
    _say_result(bag, analysis)
    print(f'{PROG}: wrote {out / "summary.json"}, {out / "report.md"}'
          + (f' and {len(figures)} figures' if figures else ''))
    return 0 if comparison is None else _comparison_status(comparison)


def _arguments(argv: Optional[List[str]]) -> argparse.Namespace:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not (args.factor > 0 and math.isfinite(args.factor)):
        parser.error(f'--factor {args.factor}: must be finite and > 0')
    if not (0 <= args.transform_timeout <= 60):
        parser.error(f'--transform-timeout {args.transform_timeout}: seconds in [0, 60]')
    if not args.world_frame.strip('/') or not args.base_frame.strip('/'):
        parser.error('--world-frame and --base-frame must name a frame')
    if args.baseline and args.no_offline and args.settle is None:
        parser.error('--baseline with --no-offline needs --settle (the default settle time '
                     'comes from the offline simulation)')
    return args


def _checked_paths(args: argparse.Namespace) -> Path:
    """The output directory, the bag's and the output's paths checked before any work."""
    out = Path(args.out) if args.out else Path(str(Path(args.bag)).rstrip('/') + '_report')
    why = path_problem(Path(args.bag))
    if why is not None:
        fail(PROG, f'{shortened(args.bag)}: {why}')
    check_out_dir(PROG, out, ('summary.json', 'report.md'))
    return out


#: A lockstep run replays in the offline simulator of its own config to far better than this
#: [m] (about 1e-11 m); a run that deviates more was not made with that config.
REPRODUCTION_TOLERANCE = 1e-6


def _reproduced(args: argparse.Namespace, analysis: 'Analysis', run: Dict[str, Any],
                warnings: List[str]) -> None:
    """The config against the data, step by step: the robot that deviates most from the offline
    simulation of the config. A lockstep run must replay exactly (else exit 2, unless
    --override-recorded-config); a run of unknown mode is said to deviate; a realtime run
    replays only roughly and is not judged."""
    deviations = [(m.max_position_deviation_from_offline, name)
                  for name, m in analysis.robots.items()
                  if m.max_position_deviation_from_offline is not None]
    if not deviations:
        return
    worst, name = max(deviations)
    from formation_control.core.time_mode import LOCKSTEP, REALTIME
    if worst <= REPRODUCTION_TOLERANCE or run.get('time_mode') == REALTIME.name:
        return
    line = (f'{name} deviates up to {worst:.3g} m from the offline simulation of the config '
            f'(a lockstep run of it replays within {REPRODUCTION_TOLERANCE:g} m)')
    if run.get('time_mode') == LOCKSTEP.name and not args.override_recorded_config:
        fail(PROG, f'the config is not the one this lockstep run was made with: {line}; give '
             '--override-recorded-config to analyse it anyway')
    warnings.append(f'the config does not reproduce the data: {line}; unless the run was '
                    'realtime, it was made with another config')
    print(f'{PROG}: warning: {warnings[-1]}', file=sys.stderr)


def _pairwise(analysis: 'Analysis', warnings: List[str]) -> None:
    """A warning when the bag has too many followers for the pairwise separation."""
    from formation_control.core.control.separation import pairwise_left_out
    left_out = pairwise_left_out(len(analysis.followers))
    if left_out:
        warnings.append(left_out)
        print(f'{PROG}: warning: {warnings[-1]}', file=sys.stderr)


def _slow(bag: 'Bag', scenario: Optional['Scenario']) -> str:
    """A realtime run slower than tau, in words, said on stderr as a finding ('' if not)."""
    if scenario is None:
        return ''
    from formation_control.analysis.provenance import slow_sampling
    slow = slow_sampling(bag, scenario.controller.sample_time) or ''
    if slow:
        print(f'{PROG}: finding: {slow}', file=sys.stderr)
    return slow


def _replanned(bag: 'Bag', warnings: List[str]) -> None:
    """A warning when the leader replanned from goals received live."""
    if len(bag.reference_plans) > 1:
        line = (f'{len(bag.reference_plans) - 1} plan(s) made from goals received live: the '
                "leader's x_d is the recorded plans; no offline comparison (the simulator "
                "knows the config's goals only)")
        warnings.append(line)
        print(f'{PROG}: {line}', file=sys.stderr)


def _ignored(bag: 'Bag', warnings: List[str]) -> None:
    """A warning per topic with recorded messages the nodes would refuse (never used as
    data), and per topic thinned by repeated stamps."""
    for line in bag.refusal_lines() + bag.thin_lines():
        warnings.append(line)
        print(f'{PROG}: warning: {line}', file=sys.stderr)


def _say_result(bag: 'Bag', analysis: 'Analysis') -> None:
    """The result line: robots, violations, and how many recorded messages were ignored."""
    if bag.truncated:
        print(f'{PROG}: bag truncated: {bag.truncation_reason}', file=sys.stderr)
    bad = analysis.violating_robots
    ignored = bag.ignored_count
    count = len(bag.robots)
    print(f'{PROG}: {count} robot{"" if count == 1 else "s"}, w_max violations: '
          + (', '.join(f'{n} ({analysis.robots[n].omega_violation_steps} steps)' for n in bad)
             if bad else 'none' if analysis.omega_max is not None
             else f'not judged ({analysis.w_max_source})')
          + ''.join(f'; {part}' for part in analysis.unanswered)
          + (f'; {ignored} recorded messages ignored (see the report\'s Warnings)'
             if ignored else ''))


def _read_bags(args: argparse.Namespace) -> Tuple['Bag', Optional['Bag']]:
    """The bag and the ``--baseline`` bag (exit 2 with one line when either is unreadable)."""
    from formation_control.bag.reader import BagReadError, read_bag, TfPlacement
    placement = (TfPlacement(args.world_frame.strip('/'), args.base_frame,
                             args.transform_timeout) if args.pose_source == 'tf' else None)
    try:
        progress = ProgressBar(f'{PROG}: reading')
        bag = read_bag(Path(args.bag), progress=progress, placement=placement)
        base_bag = read_bag(Path(args.baseline), placement=placement) if args.baseline else None
    except BagReadError as exc:
        fail(PROG, str(exc))
    if not bag.robots:
        fail(PROG, f'no robot data in {args.bag} (no odometry, command or wheel topic of a '
             'robot with a usable message): nothing to analyse')
    return bag, base_bag


def _figures(args: argparse.Namespace, bag: 'Bag', analysis: 'Analysis',
             out: Path) -> List[str]:
    """The figures written into ``out`` (names): the metrics' and, with markers, the scene."""
    from formation_control.analysis.plots import plot_all
    figures = [p.name for p in plot_all(analysis, out)]
    if MARKERS_TOPIC in bag.topics:
        from formation_control.analysis.scene import plot_scene
        try:
            figures.append(plot_scene(Path(args.bag), out / 'scene.png').name)
        except ValueError as exc:       # markers topic without a marker in it
            print(f'{PROG}: no scene figure: {exc}', file=sys.stderr)
    return figures


def _comparison_status(comparison: 'Comparison') -> int:
    """One line per robot against the baseline; 1 when a robot left the band or none could be
    judged, else 0."""
    for r in comparison.robots.values():
        if not r.judged:
            print(f'{PROG}: {r.name}: not judged, {r.reason}')
            continue
        print(f'{PROG}: {r.name}: max |D - D_baseline| = {r.max_abs_D_difference:.4f} m '
              f'after t = {r.settle_time:.1f} s, limit {r.limit:.4f} m '
              f'({comparison.factor:g} b_D): ' + ('ok' if r.within else 'EXCEEDED'))
    if not comparison.judged:
        print(f'{PROG}: the runs are too short to judge any robot against the baseline',
              file=sys.stderr)
        return 1
    if not comparison.within:
        print(f'{PROG}: the run left the baseline band', file=sys.stderr)
        return 1
    return 0


def _resolve_config(args: argparse.Namespace, bag: 'Bag', given: Optional['Scenario'],
                    warnings: List[str]) -> Tuple[Optional['Scenario'], str]:
    """The scenario to analyse with and where it came from: ``--config`` when it matches the
    bag (else exit 2 naming the difference), else the config recorded in the bag, else none
    (a line says what is left out)."""
    from formation_control.analysis.provenance import (config_differences, config_mismatch,
                                                       recorded_scenario, run_description)
    from formation_control.core.config.errors import ParameterError
    try:
        recorded = recorded_scenario(bag)
    except ParameterError as exc:
        warnings.append(f'the config recorded with the run is not valid here ({exc}); '
                        'ignored')
        print(f'{PROG}: warning: {warnings[-1]}', file=sys.stderr)
        recorded = None
    if given is not None:
        why = config_mismatch(bag, given, recorded.scenario if recorded else None)
        if why:
            fail(PROG, f'--config {args.config} does not match {args.bag}: {why}')
        if recorded is not None:
            from formation_control.core.config.parser import read_params_file
            diffs = config_differences(read_params_file(args.config), recorded.parameters)
            diffs = [d for d in diffs if not d.startswith('duration ')]   # a run's length
            if diffs:
                shown = ', '.join(diffs[:4]) + (f' and {len(diffs) - 4} more'
                                                if len(diffs) > 4 else '')
                if not args.override_recorded_config:
                    fail(PROG, f'--config {args.config} differs from the config recorded with '
                         f'{args.bag} in {len(diffs)} parameter(s): {shown} (given vs '
                         'recorded); give --override-recorded-config to analyse with it '
                         'anyway')
                warnings.append(f'--config differs from the config recorded with the run in '
                                f'{len(diffs)} parameter(s): {shown} (given vs recorded); the '
                                'analysis uses --config')
                print(f'{PROG}: warning: {warnings[-1]}', file=sys.stderr)
        return given, str(args.config)
    if recorded is not None:
        why = config_mismatch(bag, recorded.scenario, is_recorded=True)
        if why:
            fail(PROG, f'the config recorded with {args.bag} does not match its data: {why}')
        name = run_description(bag).get('config', '')
        source = f'recorded with the run{f" ({name})" if name else ""}'
        print(f'{PROG}: no --config: using the config {source}')
        return recorded.scenario, source
    warnings.append('no --config and no config recorded in the bag: D, e_theta, the bounds '
                    'b_D, b_e_theta, the offline comparison, errors.png and bounds.png are '
                    'left out (give --config CONFIG)')
    print(f'{PROG}: {warnings[-1]}', file=sys.stderr)
    return None, ''


def _checker_summary(bag: Path) -> Optional[Dict[str, Any]]:
    """The checker's summary of the run, when it lies beside the bag (run_formation.sh puts
    ``checker_summary.json`` next to ``bag/``)."""
    path = bag.resolve().parent / 'checker_summary.json'
    try:
        value = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return value if isinstance(value, dict) else None


if __name__ == '__main__':
    sys.exit(main())
