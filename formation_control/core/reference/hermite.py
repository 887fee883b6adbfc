"""The quintic Hermite segments the goal planner (:mod:`formation_control.core.reference.goals`)
joins: one segment between two knots, each with a position, a unit heading and a curvature, and
the headings the knots get. Pure: numpy only."""
from __future__ import annotations

import math
from typing import Dict

import numpy as np
from numpy.typing import NDArray

#: Goals closer than this to the point before them are dropped [m].
SAME_POINT = 1e-6


class QuinticSegment:
    """One quintic Hermite segment p(u), u in [0, 1]: coefficients c[k] of u^k per axis."""

    def __init__(self, p0: NDArray[np.float64], d0: NDArray[np.float64],
                 p1: NDArray[np.float64], d1: NDArray[np.float64], scale: float,
                 kappa0: float) -> None:
        length = float(np.hypot(*(p1 - p0)))
        v0, v1 = d0 * scale * length, d1 * scale * length
        a0 = kappa0 * (scale * length) ** 2 * np.array([-d0[1], d0[0]])
        a1 = np.zeros(2)
        self.c = np.array([p0, v0, a0 / 2.0,
                           -10 * p0 - 6 * v0 - 1.5 * a0 + 0.5 * a1 - 4 * v1 + 10 * p1,
                           15 * p0 + 8 * v0 + 1.5 * a0 - a1 + 7 * v1 - 15 * p1,
                           -6 * p0 - 3 * v0 - 0.5 * a0 + 0.5 * a1 - 3 * v1 + 6 * p1])

    def at(self, u: NDArray[np.float64], order: int) -> NDArray[np.float64]:
        """p, p' or p'' at ``u`` (shape (len(u), 2))."""
        c, w = self.c, u[:, None]
        if order == 0:
            out = ((((c[5] * w + c[4]) * w + c[3]) * w + c[2]) * w + c[1]) * w + c[0]
        elif order == 1:
            out = (((5 * c[5] * w + 4 * c[4]) * w + 3 * c[3]) * w + 2 * c[2]) * w + c[1]
        else:
            out = ((20 * c[5] * w + 12 * c[4]) * w + 6 * c[3]) * w + 2 * c[2]
        return np.asarray(out, dtype=np.float64)

    def curvature(self, u: NDArray[np.float64]) -> NDArray[np.float64]:
        d1, d2 = self.at(u, 1), self.at(u, 2)
        cross = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
        return np.asarray(cross / np.maximum(np.hypot(d1[:, 0], d1[:, 1]) ** 3, 1e-300))


def knot_headings(points: NDArray[np.float64], start_heading: float,
                  fixed: Dict[int, NDArray[np.float64]]) -> NDArray[np.float64]:
    """A unit heading per knot (see the module's docstring); ``fixed`` ones as given."""
    out = [np.array([math.cos(start_heading), math.sin(start_heading)])]
    for i in range(1, len(points) - 1):
        if i in fixed:
            out.append(fixed[i])
            continue
        direction = points[i + 1] - points[i - 1]
        norm = float(np.hypot(*direction))
        if norm < SAME_POINT:             # back to where it came from: along the way in
            direction = points[i] - points[i - 1]
            norm = float(np.hypot(*direction))
        out.append(direction / norm)
    if len(points) > 1:
        # the last goal: reached as on a circular arc from the knot before (the heading there
        # mirrored about the chord), the gentlest turn into it
        chord = points[-1] - points[-2]
        c = chord / float(np.hypot(*chord))
        d = out[-1]
        out.append(2.0 * float(np.dot(d, c)) * c - d)
    return np.array(out)
