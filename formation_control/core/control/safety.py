"""Collision avoidance beyond the paper: a discrete-time barrier on look-ahead points.

A unicycle's centre cannot move sideways, so the barrier acts on the point p = (x, y) +
l (cos theta, sin theta) a distance l ahead of the wheel axle: over one sample time its
displacement is, to first order, tau (v u + l omega u_perp), any direction in the plane.

For followers i, j with look-ahead points p_i, p_j, n = (p_i - p_j) / |p_i - p_j| and the gap
h = |p_i - p_j| - 2 (r + l), each follower keeps its own displacement over the step within

    n . (p_i(t_{k+1}) - p_i(t_k)) >= -gamma tau max(h, 0) / 2               (reciprocal half)

If both do, |p_i - p_j| at t_{k+1} >= n . (p_i - p_j)(t_{k+1}) >= 2 (r + l) + (1 - gamma tau) h
>= 2 (r + l), so the centres, each within l of its point, stay >= 2 r apart: at every step, for
the exact motion (34) over the step, not a linearisation. The command is the one closest to the
nominal (40), (41) in the metric (v, l omega) inside the box |v| <= v_max, |omega| <= omega_max
of (3), so the wheel clamp never binds because of it:

0. the nominal command, clipped to the box, is returned unchanged when it keeps every barrier
   for the exact motion;
1. else the linearised constraints cut the box into a convex polygon (it always holds (0, 0));
   the nominal command is projected onto it exactly (polygon clipping, then the nearest point);
2. the projection is checked against the exact displacement; where the linearisation was off
   (by at most tau^2 |omega| |p_dot| / 2), v is limited to the exact interval at that omega,
   and omega is halved until that interval is not empty (at omega = 0 it holds v = 0).

Scalar functions on floats and float arrays, registered for numba: the follower node and the
offline simulator run the same code.
"""
from __future__ import annotations

import math
from typing import Callable, List, Tuple

import numpy as np
from numpy.typing import NDArray

from formation_control.core._jit import drop_stale_cache, jitable, register_jitables
from formation_control.core.control.kinematics import unicycle_step
from formation_control.core.inputs.stamps import yaw_of, yaw_quaternion

#: Slack [in units of the constraint, m] of the polygon clipping: a point this close to a
#: line counts as on it (the exact check of step 2 decides what is applied).
CLIP_TOLERANCE = 1e-12
#: How often omega is halved in step 2 before it is set to zero.
OMEGA_HALVINGS = 40

#: Columns of a neighbour row: x [m], y [m], theta [rad], margin [m] (a distance taken off
#: the gap: how far the neighbour may have moved since its pose, 0 in lockstep).
NEIGHBOUR_COLUMNS = ('x', 'y', 'theta', 'margin')


@jitable
def wire_heading(theta: float) -> float:
    """The yaw [rad, in (-pi, pi]] a node reads back from the quaternion (0, 0, sin(theta/2),
    cos(theta/2)) robot_sim publishes for heading ``theta``: what the filter sees, so that the
    offline simulator feeds it the very numbers the lockstep nodes do."""
    qz, qw = yaw_quaternion(theta)
    return yaw_of(0.0, 0.0, qz, qw)


@jitable
def _clip(poly: NDArray[np.float64], count: int, out: NDArray[np.float64], ga: float,
          gb: float, c: float) -> int:
    """Sutherland-Hodgman: the part of convex polygon ``poly[:count]`` with ga a + gb b >= c,
    written to ``out``; returns its vertex count."""
    n = 0
    scale = math.sqrt(ga * ga + gb * gb)
    for k in range(count):
        a0, b0 = poly[k, 0], poly[k, 1]
        a1, b1 = poly[(k + 1) % count, 0], poly[(k + 1) % count, 1]
        s0 = ga * a0 + gb * b0 - c
        s1 = ga * a1 + gb * b1 - c
        in0 = s0 >= -CLIP_TOLERANCE * scale
        in1 = s1 >= -CLIP_TOLERANCE * scale
        if in0:
            out[n, 0] = a0
            out[n, 1] = b0
            n += 1
        if in0 != in1 and abs(s0 - s1) > 0.0:
            f = s0 / (s0 - s1)
            out[n, 0] = a0 + f * (a1 - a0)
            out[n, 1] = b0 + f * (b1 - b0)
            n += 1
    return n


@jitable
def _nearest_on_polygon(poly: NDArray[np.float64], count: int, a: float,
                        b: float) -> Tuple[float, float]:
    """The point of the convex polygon ``poly[:count]`` nearest to (a, b)."""
    best_a, best_b = poly[0, 0], poly[0, 1]
    best = (a - best_a) * (a - best_a) + (b - best_b) * (b - best_b)
    for k in range(count):
        a0, b0 = poly[k, 0], poly[k, 1]
        a1, b1 = poly[(k + 1) % count, 0], poly[(k + 1) % count, 1]
        da, db = a1 - a0, b1 - b0
        length = da * da + db * db
        f = 0.0
        if length > 0.0:
            f = min(max(((a - a0) * da + (b - b0) * db) / length, 0.0), 1.0)
        pa, pb = a0 + f * da, b0 + f * db
        d = (a - pa) * (a - pa) + (b - pb) * (b - pb)
        if d < best:
            best, best_a, best_b = d, pa, pb
    return best_a, best_b


@jitable
def _inside(poly: NDArray[np.float64], count: int, a: float, b: float) -> bool:
    """(a, b) inside the convex, counter-clockwise polygon ``poly[:count]`` (or on it)."""
    if count < 3:
        return False
    for k in range(count):
        a0, b0 = poly[k, 0], poly[k, 1]
        a1, b1 = poly[(k + 1) % count, 0], poly[(k + 1) % count, 1]
        if (a1 - a0) * (b - b0) - (b1 - b0) * (a - a0) < 0.0:
            return False
    return True


@jitable
def safety_filter(v_nominal: float, omega_nominal: float, x: float, y: float, theta: float,
                  neighbours: NDArray[np.float64], count: int, robot_radius: float,
                  lookahead: float, gamma: float, sensing_range: float, v_max: float,
                  omega_max: float, tau: float) -> Tuple[float, float, float, int]:
    """The command closest to the nominal one that keeps the barrier towards every neighbour.

    Parameters
    ----------
    v_nominal, omega_nominal : float
        The controller's command (40), (41) [m/s, rad/s].
    x, y, theta : float
        This robot's pose [m, m, rad].
    neighbours : array (>= count, 4)
        Rows of :data:`NEIGHBOUR_COLUMNS`: the other followers' poses at the same instant.
    robot_radius, lookahead, gamma, sensing_range : float
        r [m], l [m], gamma [1/s], sensing range [m] (:class:`SafetyParams`).
    v_max, omega_max, tau : float
        The box of (3) [m/s, rad/s] and the sample time [s].

    Returns
    -------
    (v [m/s], omega [rad/s], gap [m], constraints)
        ``gap``: the smallest look-ahead gap h [m] to a neighbour in range (inf: none);
        ``constraints``: how many barriers cut the box (0: the nominal command clipped to the
        box keeps every barrier exactly and comes back unchanged).
    """
    ux, uy = math.cos(theta), math.sin(theta)
    rows, used, gap = _barrier_rows(x, y, theta, neighbours, count, robot_radius, lookahead,
                                    gamma, sensing_range, tau)
    v0 = min(max(v_nominal, -v_max), v_max)
    w0 = min(max(omega_nominal, -omega_max), omega_max)
    if used == 0:
        return float(v0), float(w0), gap, 0
    low, high = _exact_interval(theta, w0, rows, used, lookahead, v_max, tau)
    if low <= v0 <= high:                       # the nominal command keeps every barrier
        return float(v0), float(w0), gap, 0
    a, b, cuts = _box_projection(ux, uy, v0, w0, rows, used, lookahead, v_max, omega_max, tau)
    v = min(max(a, -v_max), v_max)
    omega = min(max(b / lookahead, -omega_max), omega_max)
    # step 2: the exact displacement over the step
    for attempt in range(OMEGA_HALVINGS + 1):
        low, high = _exact_interval(theta, omega, rows, used, lookahead, v_max, tau)
        if low <= high:
            return float(min(max(v, low), high)), float(omega), gap, max(cuts, 1)
        omega = 0.0 if attempt == OMEGA_HALVINGS - 1 else 0.5 * omega
    return 0.0, 0.0, gap, max(cuts, 1)


@jitable
def _barrier_rows(x: float, y: float, theta: float, neighbours: NDArray[np.float64],
                  count: int, robot_radius: float, lookahead: float, gamma: float,
                  sensing_range: float, tau: float) -> Tuple[NDArray[np.float64], int, float]:
    """The barrier rows (n_x, n_y, right-hand side c: n . dp >= c) of the neighbours in range,
    how many there are, and the smallest look-ahead gap h [m] (inf: none in range)."""
    ux, uy = math.cos(theta), math.sin(theta)
    px, py = x + lookahead * ux, y + lookahead * uy
    safe = 2.0 * (robot_radius + lookahead)
    rate = gamma * tau
    rows = np.empty((max(count, 1), 3))
    used = 0
    gap = math.inf
    for j in range(count):
        qx = neighbours[j, 0] + lookahead * math.cos(neighbours[j, 2])
        qy = neighbours[j, 1] + lookahead * math.sin(neighbours[j, 2])
        dx, dy = px - qx, py - qy
        dist = math.sqrt(dx * dx + dy * dy)       # not hypot: CPython's and numba's differ
        if dist > sensing_range:
            continue
        h = dist - safe - neighbours[j, 3]
        gap = min(gap, h)
        if dist > 0.0:
            nx, ny = dx / dist, dy / dist
        else:                                   # same point: back off along the heading
            nx, ny = -ux, -uy
        rows[used, 0] = nx
        rows[used, 1] = ny
        rows[used, 2] = -0.5 * rate * max(h, 0.0)
        used += 1
    return rows, used, gap


@jitable
def _box_projection(ux: float, uy: float, v0: float, w0: float, rows: NDArray[np.float64],
                    used: int, lookahead: float, v_max: float, omega_max: float,
                    tau: float) -> Tuple[float, float, int]:
    """Step 1: the point (v [m/s], l omega [m/s]) nearest the clipped nominal command in the
    box of (3) cut by the linearised barriers, and how many barriers cut the box."""
    b_max = lookahead * omega_max
    poly = np.empty((4 + used + 1, 2))
    other = np.empty((4 + used + 1, 2))
    poly[0, 0], poly[0, 1] = v_max, -b_max
    poly[1, 0], poly[1, 1] = v_max, b_max
    poly[2, 0], poly[2, 1] = -v_max, b_max
    poly[3, 0], poly[3, 1] = -v_max, -b_max
    vertices = 4
    cuts = 0
    a0, b0 = v0, lookahead * w0
    for j in range(used):
        ga = tau * (rows[j, 0] * ux + rows[j, 1] * uy)            # n . u tau
        gb = tau * (rows[j, 1] * ux - rows[j, 0] * uy)            # n . u_perp tau
        c = rows[j, 2]
        if -abs(ga) * v_max - abs(gb) * b_max >= c:               # holds on the whole box
            continue
        cuts += 1
        vertices = _clip(poly, vertices, other, ga, gb, c)
        poly, other = other, poly
        if vertices == 0:
            break
    if vertices == 0:                       # numerically empty: the origin is always safe
        a, b = 0.0, 0.0
    elif _inside(poly, vertices, a0, b0):
        a, b = a0, b0
    else:
        a, b = _nearest_on_polygon(poly, vertices, a0, b0)
    return a, b, cuts


@jitable
def _exact_interval(theta: float, omega: float, rows: NDArray[np.float64], used: int,
                    lookahead: float, v_max: float, tau: float) -> Tuple[float, float]:
    """The speeds v [m/s] within [-v_max, v_max] that keep every barrier row exactly at
    turn rate ``omega`` [rad/s] (low > high: none). The look-ahead point's displacement is
    v (the centre's per unit v) + (the arm's), linear in v for a fixed omega."""
    low, high = -v_max, v_max
    theta_next = theta + omega * tau
    ex = lookahead * (math.cos(theta_next) - math.cos(theta))   # the arm's displacement
    ey = lookahead * (math.sin(theta_next) - math.sin(theta))
    cx, cy, _ = unicycle_step(0.0, 0.0, theta, 1.0, omega, tau)  # the centre's, per unit v
    for j in range(used):
        nx, ny, c = rows[j, 0], rows[j, 1], rows[j, 2]
        slope = nx * cx + ny * cy
        rest = c - (nx * ex + ny * ey)                          # slope v >= rest
        if slope > 0.0:
            low = max(low, rest / slope)
        elif slope < 0.0:
            high = min(high, rest / slope)
        elif rest > 0.0:
            return 1.0, -1.0                                    # no v at this omega
    return low, high


FilterFunction = Callable[..., Tuple[float, float, float, int]]
#: The modules whose functions the compiled filter inlines.
FILTER_SOURCES = ('control/safety.py', 'control/kinematics.py', 'inputs/stamps.py',
                  'floating.py', '_jit.py')
_COMPILED: List[FilterFunction] = []


def compiled_safety_filter() -> FilterFunction:
    """:func:`safety_filter` compiled by numba (cached on disk), for the follower node: the
    same results bit for bit (tested), 10 to 90 times faster than the plain Python function
    (``benchmarks/safety_cost.py``). The first call in a process compiles or loads it. It
    keeps the GIL, as the hot paths do (see ``core.hot_path.compiled.compiled``)."""
    if not _COMPILED:
        from numba import njit
        drop_stale_cache(__file__, 'safety.safety_filter', FILTER_SOURCES)
        register_jitables()
        _COMPILED.append(njit(cache=True)(safety_filter))
    return _COMPILED[0]
