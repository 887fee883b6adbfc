"""What every reference x_d(t) is (:class:`Trajectory`: position, velocity, acceleration of a
time [s], on a period), and the measures of one that the conditions use: |v_traj| of (9),
(39) and R_des of (38). Pure: numpy only."""
from __future__ import annotations

import math
from typing import Any, Callable, Tuple, Union

import numpy as np
from numpy.typing import NDArray

Time = Union[float, NDArray[np.float64]]
Vec = Tuple[NDArray[np.float64], NDArray[np.float64]]


class Trajectory:
    """A closed reference trajectory; subclasses implement the three derivatives."""

    period: float

    def position(self, t: Time) -> Vec:
        """x_d(t), y_d(t) [m]."""
        raise NotImplementedError

    def velocity(self, t: Time) -> Vec:
        """dx_d/dt, dy_d/dt [m/s]."""
        raise NotImplementedError

    def acceleration(self, t: Time) -> Vec:
        """d2x_d/dt2, d2y_d/dt2 [m/s^2]."""
        raise NotImplementedError

    def heading(self, t: Time) -> NDArray[np.float64]:
        """Direction of motion atan2(dy_d, dx_d) [rad], wrapped."""
        vx, vy = self.velocity(t)
        return np.arctan2(vy, vx)

    def samples(self, count: int = 100_000) -> NDArray[np.float64]:
        """``count`` equally spaced times covering one period [s]."""
        return np.linspace(0.0, self.period, count, endpoint=False)


def speed(trajectory: Trajectory, t: Time) -> NDArray[np.float64]:
    """|v_traj(t)| = sqrt(dx_d^2 + dy_d^2) [m/s]."""
    vx, vy = trajectory.velocity(t)
    return np.asarray(np.hypot(vx, vy), dtype=float)


def radius_of_curvature(trajectory: Trajectory, t: Time) -> NDArray[np.float64]:
    """|(dx^2 + dy^2)^1.5 / (dx ddy - dy ddx)| of (38) [m]; inf where the path is straight."""
    vx, vy = trajectory.velocity(t)
    ax, ay = trajectory.acceleration(t)
    cross = np.abs(vx * ay - vy * ax)
    num = np.hypot(vx, vy) ** 3
    with np.errstate(divide='ignore'):
        rho = np.where(cross > 0.0, num / np.where(cross > 0.0, cross, 1.0), np.inf)
    return np.asarray(rho, dtype=float)


def _refine_min(f: Callable[[float], Any], t0: float,
                half_width: float) -> Tuple[float, float]:
    """Golden-section refinement of a sampled minimum of ``f`` around ``t0``."""
    lo, hi = t0 - half_width, t0 + half_width
    ratio = (math.sqrt(5.0) - 1.0) / 2.0
    a, b = hi - ratio * (hi - lo), lo + ratio * (hi - lo)
    fa, fb = float(f(a)), float(f(b))
    for _ in range(60):
        if fa < fb:
            hi, b, fb = b, a, fa
            a = hi - ratio * (hi - lo)
            fa = float(f(a))
        else:
            lo, a, fa = a, b, fb
            b = lo + ratio * (hi - lo)
            fb = float(f(b))
    t_best = (lo + hi) / 2.0
    return t_best, float(f(t_best))


def min_radius_of_curvature(trajectory: Trajectory,
                            count: int = 100_000) -> Tuple[float, float]:
    """R_des^min of (38) [m] and the time [s] where it occurs, sampled then refined."""
    t = trajectory.samples(count)
    rho = radius_of_curvature(trajectory, t)
    k = int(np.argmin(rho))
    if not math.isfinite(float(rho[k])):
        return math.inf, 0.0
    t_best, rho_best = _refine_min(lambda s: radius_of_curvature(trajectory, s),
                                   float(t[k]), trajectory.period / count)
    if rho_best > rho[k]:
        return float(rho[k]), float(t[k])
    return rho_best, t_best % trajectory.period


def max_speed(trajectory: Trajectory, count: int = 100_000) -> Tuple[float, float]:
    """|v_traj^sup| of (9), (39) [m/s] and the time [s] where it occurs."""
    t = trajectory.samples(count)
    s = speed(trajectory, t)
    k = int(np.argmax(s))
    t_best, neg = _refine_min(lambda x: -speed(trajectory, x), float(t[k]),
                              trajectory.period / count)
    if -neg < s[k]:
        return float(s[k]), float(t[k])
    return -neg, t_best % trajectory.period
