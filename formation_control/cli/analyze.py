"""``analyze BAG [--config CONFIG] [--out DIR]``: a recorded run's metrics, report and figures.

Reads a rosbag2 MCAP bag directory (or a lone ``.mcap``), computes per-robot metrics (max |v|,
max |omega_cmd|, every w_max violation with time and place, wheel saturation, and with the
config: D and e_theta against the bounds b_D, b_e_theta, time to enter and stay within them,
final formation error, deviation from the offline simulator) and writes ``DIR/summary.json``,
``DIR/report.md`` and the figures (PNG). A truncated bag is analysed up to its last complete
chunk and reported as such. Exit code 0 on success, 2 when the bag or the config is unreadable.
No ROS graph is needed.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import List, Optional

from formation_control.cli.common import fail, load_or_exit

PROG = 'analyze'


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=PROG, description=__doc__.split('\n\n')[0],
                                     epilog='Exit codes: 0 ok, 2 unreadable bag or config.')
    parser.add_argument('bag', help='bag directory (metadata.yaml + *.mcap) or a .mcap file')
    parser.add_argument('--config', help='the params file the run used (bounds, offline '
                        'comparison, D and e_theta)')
    parser.add_argument('--out', help='output directory (default: <bag>_report)')
    parser.add_argument('--no-plots', action='store_true', help='metrics and report only')
    parser.add_argument('--no-offline', action='store_true',
                        help='skip the offline-simulator comparison')
    return parser


def main(argv: Optional[List[str]] = None) -> int:
    args = build_parser().parse_args(argv)
    scenario = load_or_exit(PROG, args.config) if args.config else None
    # imported here so that --help stays fast
    from formation_control.analysis.metrics import analyze_bag
    from formation_control.analysis.report import render_markdown
    from formation_control.bag.reader import BagReadError, read_bag
    try:
        bag = read_bag(Path(args.bag))
    except BagReadError as exc:
        fail(PROG, str(exc))
    if not bag.robots:
        print(f'{PROG}: warning: no robot topics in {args.bag}', file=sys.stderr)
    analysis = analyze_bag(bag, scenario, compare_offline=not args.no_offline)
    out = Path(args.out) if args.out else Path(str(Path(args.bag)).rstrip('/') + '_report')
    out.mkdir(parents=True, exist_ok=True)
    figures: List[str] = []
    if not args.no_plots and bag.robots:
        from formation_control.analysis.plots import plot_all
        figures = [p.name for p in plot_all(analysis, out)]
    summary = analysis.to_dict()
    summary['figures'] = figures
    (out / 'summary.json').write_text(json.dumps(summary, indent=2, allow_nan=False) + '\n')
    (out / 'report.md').write_text(render_markdown(analysis, figures))
    if bag.truncated:
        print(f'{PROG}: bag truncated: {bag.truncation_reason}', file=sys.stderr)
    bad = analysis.violating_robots
    print(f'{PROG}: {len(bag.robots)} robots, w_max violations: '
          + (', '.join(f'{n} ({analysis.robots[n].omega_violation_steps} steps)' for n in bad)
             if bad else 'none'))
    print(f'{PROG}: wrote {out / "summary.json"}, {out / "report.md"}'
          + (f' and {len(figures)} figures' if figures else ''))
    return 0


if __name__ == '__main__':
    sys.exit(main())
