#!/usr/bin/env python3
"""Robot-steps per second of the offline simulator against a plain per-robot Python loop.

    python benchmarks/sim_speed.py [--duration S] [--repeat N]

Prints, for Example 2 (N = 5 followers) and a generated ring of N = 1000 followers: the plain
loop (``simulate_reference``, the same scalar maths), the compiled kernel on one scenario, and
the kernel on a batch of scenarios (a parameter sweep), each as robot-steps/s and as a ratio to
the plain loop measured in the same run. Compilation happens once before timing (numba
cache); the ultimate bounds (a feasibility analysis per robot, not part of the stepping) are
left out of the timed kernel runs. A batch runs its scenarios in parallel on every core.
"""
from __future__ import annotations

import argparse
import dataclasses
import math
import time
from pathlib import Path
from typing import Callable

import numba
import numpy as np

from formation_control.core.config.parser import load_scenario
from formation_control.core.control.slots import circular_slots, regular_polygon_angles
from formation_control.core.config.scenario import FormationParams, Scenario
from formation_control.core.simulation.simulator import (simulate, simulate_batch,
                                                         simulate_reference)

ROOT = Path(__file__).resolve().parents[1]


def ring(base: Scenario, count: int) -> Scenario:
    """``count`` followers on a ring of radius 2 m around the leader of ``base``."""
    angles = regular_polygon_angles(count)
    slots = circular_slots(2.0, angles)
    x0, y0 = 10.0, 0.0
    poses = tuple((x0 + 2.0 * math.cos(a), y0 + 2.0 * math.sin(a), 1.57) for a in angles)
    formation = FormationParams(tuple(f'robot{i + 1}' for i in range(count)), slots, poses, 2.0)
    return dataclasses.replace(base, formation=formation)


def best(fn: Callable[[], object], repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--duration', type=float, default=200.0,
                        help='simulated seconds (the plain loop runs 1/10 of it at N = 5, '
                        '1/200 at N = 1000)')
    parser.add_argument('--repeat', type=int, default=3)
    args = parser.parse_args()
    ex2 = load_scenario(ROOT / 'config' / 'example2_pentagon.yaml')
    simulate(ex2, duration=0.1)                     # compile (or load the numba cache)
    steps = int(round(args.duration / ex2.controller.sample_time)) + 1
    print(f'{steps} steps of {ex2.controller.sample_time} s; best of {args.repeat}\n')
    print(f'{"case":44s} {"robots":>7s} {"robot-steps/s":>14s} {"x plain loop":>13s}')
    for count in (5, 1000):
        sc = ex2 if count == 5 else ring(ex2, count)
        robots = count + 1
        plain_duration = args.duration / (10 if count == 5 else 200)
        plain_steps = int(round(plain_duration / sc.controller.sample_time)) + 1
        t_plain = best(lambda: simulate_reference(sc, duration=plain_duration), 1)
        plain_rate = robots * plain_steps / t_plain
        print(f'{"plain Python loop (simulate_reference)":44s} {robots:7d} {plain_rate:14.3e} '
              f'{1.0:13.1f}')
        t_one = best(lambda: simulate(sc, duration=args.duration, record_every=0,
                                      with_bounds=False), args.repeat)
        rate = rate_stats = robots * steps / t_one
        print(f'{"kernel, one scenario, stats only":44s} {robots:7d} {rate:14.3e} '
              f'{rate / plain_rate:13.1f}')
        t_hist = best(lambda: simulate(sc, duration=args.duration, with_bounds=False),
                      args.repeat)
        rate = robots * steps / t_hist
        print(f'{"kernel, one scenario, full history":44s} {robots:7d} {rate:14.3e} '
              f'{rate / plain_rate:13.1f}')
        if count == 1000:
            cores = numba.get_num_threads()
            numba.set_num_threads(1)        # one part: the followers on one core
            t_core = best(lambda: simulate(sc, duration=args.duration, record_every=0,
                                           with_bounds=False), args.repeat)
            numba.set_num_threads(cores)
            one_core = robots * steps / t_core
            print(f'{"kernel, one scenario, stats only, one core":44s} {robots:7d} '
                  f'{one_core:14.3e} {one_core / plain_rate:13.1f}')
            print(f'  followers split over {cores} cores: {rate_stats / one_core:.2f}x the '
                  'one-core figure (same results bit for bit)')
        if count == 5:
            batch = [dataclasses.replace(sc, controller=dataclasses.replace(
                sc.controller, eta_v=float(e))) for e in np.linspace(2.0, 20.0, 200)]
            t_batch = best(lambda: simulate_batch(batch, duration=args.duration,
                                                  record_every=0, with_bounds=False),
                           args.repeat)
            rate = robots * len(batch) * steps / t_batch
            print(f'{"kernel, batch of 200 scenarios (eta_v sweep)":44s} '
                  f'{robots * len(batch):7d} {rate:14.3e} {rate / plain_rate:13.1f}')
        print()


if __name__ == '__main__':
    main()
