#!/usr/bin/env python3
"""Cost of the collision-avoidance filter per step, against the plain controller (40), (41).

    python benchmarks/safety_cost.py [--scenes N] [--quadprog DIR]

For 5 and 50 neighbours, all within sensing range (the worst case: none is left out):

* plain Python: one controller step, and one controller step plus the filter
  (formation_control.core.control.safety.safety_filter), in microseconds and as a ratio; and what
  the follower node runs: the controller in Python, the filter compiled (compiled_safety_filter);
* the offline simulator's path (the same functions compiled by numba), the same two figures;
* the solver of step 1, the projection onto the linearised barriers: the closed form used
  (polygon clipping, numba) against the well-kept dense QP solver quadprog (Goldfarb-Idnani)
  on the same problems, with the largest difference of their solutions. quadprog is not a
  dependency of the package: give ``--quadprog DIR`` where ``pip install --target DIR
  quadprog==0.1.14`` put it (or have it importable) to include it.
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path
from typing import Any, Callable, List, Tuple

import numpy as np
from numba import njit

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))          # the working tree, not the installed copy

from formation_control.core.control import safety  # noqa: E402
from formation_control.core._jit import jitable  # noqa: E402
from formation_control.core.control.controller import tracking_command  # noqa: E402

# Table I robot, the crossing example's body
R, L, GAMMA, RANGE, V_MAX, W_MAX, TAU = 0.08, 0.02, 5.0, 3.0, 0.52, 11.5, 0.01


def scenes(count: int, neighbours: int, seed: int = 1) -> List[Tuple[Any, ...]]:
    """Random scenes: this robot at the origin heading +x, driving at its neighbours placed
    0.25..0.9 m around it (every one in range, the gap >= 0)."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(count):
        angle = rng.uniform(-math.pi, math.pi, neighbours)
        dist = rng.uniform(0.25, 0.9, neighbours)
        rows = np.column_stack([dist * np.cos(angle), dist * np.sin(angle),
                                rng.uniform(-math.pi, math.pi, neighbours),
                                np.zeros(neighbours)])
        goal = (rng.uniform(0.5, 2.0), rng.uniform(-1.0, 1.0))
        out.append((goal, rows))
    return out


def per_call(func: Callable[[], Any], repeat: int) -> float:
    """Mean microseconds per call of ``func`` (best of 3 rounds of ``repeat`` calls)."""
    best = math.inf
    for _ in range(3):
        start = time.perf_counter()
        for _ in range(repeat):
            func()
        best = min(best, (time.perf_counter() - start) / repeat)
    return best * 1e6


@jitable
def controller_step(goal: Tuple[float, float]) -> Tuple[float, float]:
    out = tracking_command(goal[0], goal[1], 0.0, 0.0, 0.0, 0.1, V_MAX, W_MAX, 10.0, 10.0, 7.9,
                           TAU, math.inf)
    return out[0], out[1]


def filtered_step(goal: Tuple[float, float], rows: Any) -> Tuple[float, float]:
    v, w = controller_step(goal)
    out = safety.safety_filter(v, w, 0.0, 0.0, 0.0, rows, rows.shape[0], R, L, GAMMA, RANGE,
                               V_MAX, W_MAX, TAU)
    return out[0], out[1]


controller_jit = njit(cache=False)(controller_step)
filtered_jit = njit(cache=False)(filtered_step)


def linear_problem(goal: Tuple[float, float], rows: Any) -> Tuple[Any, Any, Any]:
    """Step 1 as a QP in z = (v, l omega): min |z - z0|^2 s.t. C^T z >= b (box + barriers)."""
    v, w = controller_step(goal)
    z0 = np.array([min(max(v, -V_MAX), V_MAX), L * min(max(w, -W_MAX), W_MAX)])
    px, py = L, 0.0
    cons, rhs = [], []
    for x, y, th, _ in rows:
        dx, dy = px - (x + L * math.cos(th)), py - (y + L * math.sin(th))
        d = math.sqrt(dx * dx + dy * dy)
        nx, ny = dx / d, dy / d
        cons.append((TAU * nx, TAU * ny))                 # heading 0: u = (1, 0), u_perp = (0, 1)
        rhs.append(-0.5 * GAMMA * TAU * max(d - 2 * (R + L), 0.0))
    for c, b in (((1.0, 0.0), -V_MAX), ((-1.0, 0.0), -V_MAX), ((0.0, 1.0), -L * W_MAX),
                 ((0.0, -1.0), -L * W_MAX)):
        cons.append(c)
        rhs.append(b)
    return z0, np.array(cons, dtype=float).T.copy(), np.array(rhs, dtype=float)


@njit(cache=False)
def clip_project(z0: Any, cons: Any, rhs: Any) -> Tuple[float, float]:
    """The closed form of step 1 (as in safety_filter): clip the box, project on the polygon."""
    m = cons.shape[1] - 4
    poly = np.empty((m + 5, 2))
    other = np.empty((m + 5, 2))
    b_max = L * W_MAX
    poly[0, 0], poly[0, 1] = V_MAX, -b_max
    poly[1, 0], poly[1, 1] = V_MAX, b_max
    poly[2, 0], poly[2, 1] = -V_MAX, b_max
    poly[3, 0], poly[3, 1] = -V_MAX, -b_max
    count = 4
    for j in range(m):
        count = safety._clip(poly, count, other, cons[0, j], cons[1, j], rhs[j])
        poly, other = other, poly
    if safety._inside(poly, count, z0[0], z0[1]):
        return z0[0], z0[1]
    return safety._nearest_on_polygon(poly, count, z0[0], z0[1])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--scenes', type=int, default=400, help='scenes per case (400)')
    parser.add_argument('--quadprog', help='directory holding the quadprog package')
    args = parser.parse_args()
    if args.quadprog:
        sys.path.insert(0, args.quadprog)
    try:
        import quadprog  # type: ignore[import-not-found]
    except ImportError:
        quadprog = None
    print(f'safety_cost: {args.scenes} scenes per case, every neighbour in range; '
          'microseconds per step', flush=True)
    for neighbours in (5, 50):
        cases = scenes(args.scenes, neighbours)
        controller_jit(cases[0][0])
        filtered_jit(*cases[0])
        it = iter(cases * 100)

        def plain_py() -> Any:
            return controller_step(next(it)[0])

        def filt_py() -> Any:
            return filtered_step(*next(it))

        def plain_jit() -> Any:
            return controller_jit(next(it)[0])

        def filt_jit() -> Any:
            return filtered_jit(*next(it))

        compiled = safety.compiled_safety_filter()

        def filt_node() -> Any:           # what follower_controller calls: compiled, from Python
            goal, rows = next(it)
            v, w = controller_step(goal)
            return compiled(v, w, 0.0, 0.0, 0.0, rows, rows.shape[0], R, L, GAMMA, RANGE,
                            V_MAX, W_MAX, TAU)

        filt_node()
        n = args.scenes
        py0, py1 = per_call(plain_py, n), per_call(filt_py, n)
        node = per_call(filt_node, n)
        jit0, jit1 = per_call(plain_jit, n), per_call(filt_jit, n)
        print(f'{neighbours:3d} neighbours  Python: controller {py0:8.2f} us, with the filter '
              f'{py1:8.2f} us ({py1 / py0:6.1f}x); the node calls it compiled: {node:6.2f} us '
              f'({node / py0:5.1f}x)')
        print(f'{"":15s}simulator (numba): controller {jit0:6.3f} us, with the filter '
              f'{jit1:7.3f} us ({jit1 / jit0:6.1f}x)')
        problems = [linear_problem(*c) for c in cases]
        clip_project(*problems[0])
        ip = iter(problems * 100)
        closed = per_call(lambda: clip_project(*next(ip)), n)
        line = f'{"":15s}step 1 solver: closed form (numba) {closed:7.3f} us'
        if quadprog is not None:
            G = np.eye(2)

            def solve_qp(p: Any) -> Any:
                return quadprog.solve_qp(G, p[0], p[1], p[2], 0)[0]

            worst = max(float(np.max(np.abs(np.array(clip_project(*p)) - solve_qp(p))))
                        for p in problems)
            qp = per_call(lambda: solve_qp(next(ip)), n)
            line += (f', quadprog {qp:7.3f} us ({qp / closed:5.1f}x the closed form; '
                     f'solutions within {worst:.1e})')
        else:
            line += ' (quadprog not importable: --quadprog DIR to compare)'
        print(line)
    return 0


if __name__ == '__main__':
    sys.exit(main())
