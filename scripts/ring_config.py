#!/usr/bin/env python3
"""Write a params file with N followers on a ring around the Example 2 leader.

    scripts/ring_config.py N [--radius R] [--base CONFIG] [--out FILE]

The followers start --behind (default 1 m) their slots, heading along the path, so that each
catches up from behind and D never passes through 0. Starting on the slot (D = 0, the singular
point of (4)) or reaching it from the side makes the direction to the goal swing and the
backward difference (7) exceed Omega_max for a few steps: the offline simulator shows w_max
violations then although every condition of check_formation holds (those are asymptotic).
The robot, controller and trajectory come from --base (default config/example2_pentagon.yaml).
Check the result with `check_formation FILE` and `simulate FILE` before running it.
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
    parser.add_argument('--behind', type=float, default=1.0,
                        help='start this far behind the slot, along the direction of travel [m]')
    parser.add_argument('--base', default=str(ROOT / 'config' / 'example2_pentagon.yaml'))
    parser.add_argument('--out', help='output file (default: stdout)')
    args = parser.parse_args()
    if args.count < 1:
        parser.error('count must be >= 1')
    tree = yaml.safe_load(Path(args.base).read_text())
    params = tree['/**']['ros__parameters']
    angles = [2.0 * math.pi * i / args.count for i in range(args.count)]
    x0, y0, theta0 = params['leader']['initial_pose']
    poses = []
    for a in angles:       # on the slot, moved back along the direction of travel
        poses += [round(x0 + args.radius * math.cos(theta0 + a) - args.behind * math.cos(theta0),
                        6),
                  round(y0 + args.radius * math.sin(theta0 + a) - args.behind * math.sin(theta0),
                        6), theta0]
    params['formation'] = {
        'radius': args.radius,
        'angles': angles,
        'followers': [f'robot{i + 1}' for i in range(args.count)],
        'initial_poses': poses,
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
