#!/usr/bin/env python3
"""Robot-steps per second of a sweep against the simulator's own batched kernel, in one run.

    python benchmarks/sweep_speed.py [--samples N] [--duration S] [--workers N]

The floor is ``benchmarks/sim_speed.py``'s batched figure: 200 Example 2 scenarios (an eta_v
sweep) in one kernel call on every core, statistics only, no bounds, nothing validated. The
sweep is what ``sweep`` runs: every sample drawn, validated, checked (conditions, per-slot check,
bounds) and simulated with the followers' closest approach tracked, on a process pool of
``--workers`` processes (default: the cores), timed from the pool's start to the last row (the
figure ``sweep`` prints). The floor is measured before and after the sweeps (this machine's
speed drifts by tens of per cent within minutes); each line gives its ratio to their mean.
"""
from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import numpy as np

from formation_control.core.config.parser import load_scenario, read_params_file
from formation_control.core.simulation.simulator import simulate, simulate_batch
from formation_control.sweep.evaluate import SweepSpec
from formation_control.sweep.executors import default_workers, run
from formation_control.sweep.space import parse_vary

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / 'config' / 'example2_pentagon.yaml'


def floor_rate(duration: float) -> float:
    """sim_speed.py's batched figure [robot-steps/s]: best of two."""
    ex2 = load_scenario(CONFIG)
    simulate(ex2, duration=0.1)                     # compile (or load the numba cache)
    batch = [dataclasses.replace(ex2, controller=dataclasses.replace(ex2.controller,
                                                                     eta_v=float(e)))
             for e in np.linspace(2.0, 20.0, 200)]
    steps = int(round(duration / ex2.controller.sample_time)) + 1
    best = float('inf')
    for _ in range(2):
        t0 = time.perf_counter()
        simulate_batch(batch, duration=duration, record_every=0, with_bounds=False)
        best = min(best, time.perf_counter() - t0)
    return 6 * len(batch) * steps / best


def sweep_rate(samples: int, duration: float, workers: int) -> tuple[float, float]:
    """(robot-steps/s, seconds) of a sweep of Example 2 over eta_v and R_f."""
    spec = SweepSpec(read_params_file(CONFIG), (parse_vary('controller.eta_v=1.0..12.0'),
                                                parse_vary('formation.radius=0.5..3.0')),
                     1, duration, None, 5)
    rows, info = run(spec, samples, workers, None, lambda line: None)
    steps = sum(r.measured.robot_steps for r in rows if r.measured is not None)
    return steps / info['seconds'], info['seconds']


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--samples', type=int, default=2000)
    parser.add_argument('--duration', type=float, default=200.0)
    parser.add_argument('--workers', type=int, default=default_workers())
    args = parser.parse_args()
    before = floor_rate(args.duration)
    pool, pool_s = sweep_rate(args.samples, args.duration, args.workers)
    few = max(1, args.samples // 4)
    one, one_s = sweep_rate(few, args.duration, 1)
    after = floor_rate(args.duration)
    floor = (before + after) / 2.0
    print(f'{args.duration:g} s of Example 2 (tau 0.01 s, 6 robots); '
          f'{args.workers} workers for the sweep\n')
    print(f'{"case":58s} {"robot-steps/s":>14s} {"x floor":>8s}')
    for name, rate in (('floor: batched kernel, 200 scenarios, all cores (before)', before),
                       ('floor: the same (after)', after),
                       (f'sweep, {args.samples} scenarios, {args.workers} processes '
                        f'({pool_s:.1f} s)', pool),
                       (f'sweep, {few} scenarios, this process ({one_s:.1f} s)', one)):
        print(f'{name:58s} {rate:14.3e} {rate / floor:8.2f}')
    print(f'\none process against one core of the floor: {one / (floor / args.workers):.2f}')


if __name__ == '__main__':
    main()
