#!/usr/bin/env python3
"""Write a params file with N followers on a ring around the Example 2 leader.

    scripts/ring_config.py N [--radius R] [--base CONFIG] [--out FILE]

The followers start on their slots (formation.initial_poses left to its default); the robot,
controller and trajectory come from --base (default config/example2_pentagon.yaml). Check the
result with `check_formation FILE` before running it: (38) and (39) bound the radius.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('count', type=int, help='number of followers')
    parser.add_argument('--radius', type=float, default=3.0, help='R_f [m]')
    parser.add_argument('--base', default=str(ROOT / 'config' / 'example2_pentagon.yaml'))
    parser.add_argument('--out', help='output file (default: stdout)')
    args = parser.parse_args()
    if args.count < 1:
        parser.error('count must be >= 1')
    tree = yaml.safe_load(Path(args.base).read_text())
    params = tree['/**']['ros__parameters']
    params['formation'] = {
        'radius': args.radius,
        'angles': [2.0 * math.pi * i / args.count for i in range(args.count)],
        'followers': [f'robot{i + 1}' for i in range(args.count)],
    }
    text = (f'# {args.count} followers on a ring of R_f = {args.radius} m around the leader of '
            f'{Path(args.base).name} (scripts/ring_config.py)\n'
            + yaml.safe_dump(tree, sort_keys=False, default_flow_style=None))
    if args.out:
        Path(args.out).write_text(text)
    else:
        sys.stdout.write(text)
    return 0


if __name__ == '__main__':
    sys.exit(main())
