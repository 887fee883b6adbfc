#!/usr/bin/env python3
"""What a node's start-up costs: import and construction of robot_sim, follower_controller and
the checker (Example 2, realtime), each in a fresh Python process, with numba's cache warm
(filled by a first run) and cold (an empty cache directory: every compiled path compiled).

    python benchmarks/startup.py [--repeat R] [--checkout DIR]

Prints the median over R processes of the seconds from the first import to the constructed
node, and to its compiled paths loaded (in the background: the node answers on its Python path
until then), per node and cache. ``--checkout`` measures another checkout of the project (its own
.venv and sources) in the same run, to compare. Not a test: figures.
"""
from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Dict, List, Tuple

ROOT = Path(__file__).resolve().parents[1]

CHILD = r'''
import sys, time
start = time.perf_counter()
sys.path.insert(0, {root!r})
import rclpy
from rclpy.context import Context
from rclpy.parameter import Parameter
from formation_control.core.config.parser import read_params_file
module, cls = {target!r}
node_class = getattr(__import__(module, fromlist=[cls]), cls)
flat = dict(read_params_file({config!r}))
flat.update(time_mode='realtime', robot_name='robot1')
params = [Parameter(k, value=v) for k, v in flat.items()]
context = Context()
rclpy.init(context=context, domain_id={domain})
kwargs = dict(namespace='robot1') if cls != 'Checker' else {{}}
node = node_class(context=context, parameter_overrides=params, **kwargs)
built = time.perf_counter() - start
try:
    from formation_control.core.hot_path.compiled import wait_loaded
    wait_loaded(600)
except ImportError:        # a checkout without compiled hot paths
    pass
print(built, time.perf_counter() - start)
node.destroy_node()
rclpy.try_shutdown(context=context)
'''

NODES = {
    'robot_sim': ('formation_control.nodes.robot_sim.robot_sim', 'RobotSim'),
    'follower_controller': ('formation_control.nodes.follower.follower_controller',
                            'FollowerController'),
    'checker': ('formation_control.nodes.checker.checker', 'Checker'),
}


def seconds(checkout: Path, target: tuple, cache: str) -> Tuple[float, float]:
    """(built, compiled paths loaded) [s from the first import] of one node, one process."""
    code = CHILD.format(root=str(checkout), target=target, domain=190 + os.getpid() % 30,
                        config=str(checkout / 'config' / 'example2_pentagon.yaml'))
    env = dict(os.environ, NUMBA_CACHE_DIR=cache)
    out = subprocess.run([str(checkout / '.venv' / 'bin' / 'python'), '-c', code], env=env,
                         capture_output=True, text=True, timeout=300, check=True)
    built, loaded = out.stdout.strip().splitlines()[-1].split()
    return float(built), float(loaded)


def measure(checkout: Path, repeat: int) -> Dict[str, List[Tuple[float, float]]]:
    figures: Dict[str, List[Tuple[float, float]]] = {}
    for name, target in NODES.items():
        with tempfile.TemporaryDirectory() as warm:
            seconds(checkout, target, warm)                     # fills the cache
            figures[f'{name}, warm cache'] = [seconds(checkout, target, warm)
                                              for _ in range(repeat)]
        cold = []
        for _ in range(max(1, repeat // 2)):
            with tempfile.TemporaryDirectory() as empty:
                cold.append(seconds(checkout, target, empty))
        figures[f'{name}, cold cache'] = cold
    return figures


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--repeat', type=int, default=5)
    parser.add_argument('--checkout', type=Path, help='another checkout, to compare')
    args = parser.parse_args()
    checkouts = [ROOT] + ([args.checkout.resolve()] if args.checkout else [])
    results = {c: measure(c, args.repeat) for c in checkouts}
    print('seconds from the first import: the node built / its compiled paths loaded')
    for name in results[ROOT]:
        line = f'{name:30s} ' + '  '.join(
            f'{statistics.median(b for b, _ in results[c][name]):5.2f} / '
            f'{statistics.median(w for _, w in results[c][name]):5.2f} ({c.name})'
            for c in checkouts)
        print(line)
    sys.stdout.flush()


if __name__ == '__main__':
    main()
