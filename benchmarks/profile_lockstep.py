#!/usr/bin/env python3
"""Where a lockstep step's time goes: cProfile of the whole formation in one process.

    python benchmarks/profile_lockstep.py [CONFIG] [--seconds S] [--top N]
                                          [--publish bytes|objects|both]

Runs the ``formation`` executable (every node in one process, the events executor, the checker,
no recorder) in lockstep for S simulated seconds (default 10) under cProfile, on a ROS domain
of its own, and prints the real-time factor and the top N functions by own time, once per way
of publishing (CDR bytes, the default, and rclpy message objects, the earlier path).
"""
from __future__ import annotations

import argparse
import cProfile
import io
import os
import pstats
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import List

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def profile(config: Path, seconds: float, serialized: bool, top: int) -> None:
    from formation_control.nodes.one_process import all_nodes as formation
    with tempfile.TemporaryDirectory() as tmp:
        args = ['formation', '--ros-args', '--params-file', str(config),
                '-p', 'time_mode:=lockstep', '-p', 'use_sim_time:=true',
                '-p', 'executor:=events', '-p', f'run_duration:={seconds}',
                '-p', 'wait_for_nodes:=[checker]',
                '-p', f"summary_path:='{tmp}/checker_summary.json'",
                '-p', f'serialized_publish:={str(serialized).lower()}']
        profiler = cProfile.Profile()
        threads: List[cProfile.Profile] = []
        original = threading.Thread.run

        def profiled_run(thread: threading.Thread) -> None:   # the events executor's thread
            own = cProfile.Profile()
            threads.append(own)
            own.runcall(original, thread)
        threading.Thread.run = profiled_run  # type: ignore[method-assign]
        start = time.perf_counter()
        profiler.enable()
        try:
            formation.main(args)
        except SystemExit:
            pass
        finally:
            profiler.disable()
            threading.Thread.run = original  # type: ignore[method-assign]
        wall = time.perf_counter() - start
    out = io.StringIO()
    stats = pstats.Stats(profiler, *threads, stream=out)
    # the main thread only waits (sleeps) while the events executor's thread spins
    stats.sort_stats('tottime')
    stats.print_stats(top)
    way = 'CDR bytes' if serialized else 'rclpy message objects'
    print(f'== publishing {way}: {seconds:g} s simulated in {wall:.1f} s wall under cProfile '
          f'(start-up included; real-time factor {seconds / wall:.2f})')
    lines = out.getvalue().splitlines()
    first = next(i for i, line in enumerate(lines) if line.strip().startswith('ncalls'))
    print('\n'.join(line for line in lines[first - 2:first + top + 1]
                    if 'time.sleep' not in line))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('config', nargs='?', default=str(ROOT / 'config/example2_pentagon.yaml'))
    parser.add_argument('--seconds', type=float, default=10.0)
    parser.add_argument('--top', type=int, default=15)
    parser.add_argument('--publish', choices=('bytes', 'objects', 'both'), default='both')
    args = parser.parse_args()
    os.environ.setdefault('ROS_DOMAIN_ID', '96')
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    ways = {'bytes': [True], 'objects': [False], 'both': [False, True]}[args.publish]
    for serialized in ways:
        profile(Path(args.config), args.seconds, serialized, args.top)
    return 0


if __name__ == '__main__':
    sys.exit(main())
