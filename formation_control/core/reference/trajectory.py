"""Reference trajectories x_d(t) with velocity and acceleration (Note 1, Assumption 1).

All are closed curves with a period T [s]; methods take a time in s (float or numpy array) and
return ``(x, y)`` in m, m/s or m/s^2. Shapes (omega = 2 pi / T):

- ellipse:    x = cx + a cos(omega t),  y = cy + b sin(omega t)           (Examples 1, 3)
- circle:     the ellipse with a = b = radius                             (Example 2)
- lemniscate: x = cx + a cos(omega t),  y = cy + b sin(2 omega t)         (figure eight, Gerono)
- waypoints:  closed C2 cubic spline through the points, run at constant ``speed`` [m/s]
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, Callable, Tuple, Union

import numpy as np
from numpy.typing import NDArray

from formation_control.core.config.errors import ParameterError
from formation_control.core.config.scenario import TrajectoryParams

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


@dataclass(frozen=True)
class Ellipse(Trajectory):
    """x = cx + a cos(2 pi t / T), y = cy + b sin(2 pi t / T)."""

    center_x: float
    center_y: float
    semi_x: float
    semi_y: float
    period: float

    @property
    def rate(self) -> float:
        """2 pi / T [rad/s]."""
        return 2.0 * math.pi / self.period

    def position(self, t: Time) -> Vec:
        phase = self.rate * np.asarray(t, dtype=float)
        return (self.center_x + self.semi_x * np.cos(phase),
                self.center_y + self.semi_y * np.sin(phase))

    def velocity(self, t: Time) -> Vec:
        w = self.rate
        phase = w * np.asarray(t, dtype=float)
        return -self.semi_x * w * np.sin(phase), self.semi_y * w * np.cos(phase)

    def acceleration(self, t: Time) -> Vec:
        w = self.rate
        phase = w * np.asarray(t, dtype=float)
        return -self.semi_x * w * w * np.cos(phase), -self.semi_y * w * w * np.sin(phase)


@dataclass(frozen=True)
class Lemniscate(Trajectory):
    """Figure eight: x = cx + a cos(2 pi t / T), y = cy + b sin(4 pi t / T)."""

    center_x: float
    center_y: float
    semi_x: float
    semi_y: float
    period: float

    @property
    def rate(self) -> float:
        """2 pi / T [rad/s]."""
        return 2.0 * math.pi / self.period

    def position(self, t: Time) -> Vec:
        phase = self.rate * np.asarray(t, dtype=float)
        return (self.center_x + self.semi_x * np.cos(phase),
                self.center_y + self.semi_y * np.sin(2.0 * phase))

    def velocity(self, t: Time) -> Vec:
        w = self.rate
        phase = w * np.asarray(t, dtype=float)
        return -self.semi_x * w * np.sin(phase), 2.0 * self.semi_y * w * np.cos(2.0 * phase)

    def acceleration(self, t: Time) -> Vec:
        w = self.rate
        phase = w * np.asarray(t, dtype=float)
        return (-self.semi_x * w * w * np.cos(phase),
                -4.0 * self.semi_y * w * w * np.sin(2.0 * phase))


def _thomas(lower: NDArray[np.float64], diagonal: NDArray[np.float64],
            upper: NDArray[np.float64], rhs: NDArray[np.float64]) -> NDArray[np.float64]:
    """x of the tridiagonal system lower[i] x[i-1] + diagonal[i] x[i] + upper[i] x[i+1] =
    rhs[i] (lower[0], upper[-1] unused), in O(n)."""
    n = rhs.size
    c = np.empty(n)
    d = np.empty(n)
    c[0] = upper[0] / diagonal[0]
    d[0] = rhs[0] / diagonal[0]
    for i in range(1, n):
        denominator = diagonal[i] - lower[i] * c[i - 1]
        c[i] = upper[i] / denominator if i < n - 1 else 0.0
        d[i] = (rhs[i] - lower[i] * d[i - 1]) / denominator
    x = np.empty(n)
    x[-1] = d[-1]
    for i in range(n - 2, -1, -1):
        x[i] = d[i] - c[i] * x[i + 1]
    return x


def cyclic_tridiagonal(lower: NDArray[np.float64], diagonal: NDArray[np.float64],
                       upper: NDArray[np.float64], rhs: NDArray[np.float64]
                       ) -> NDArray[np.float64]:
    """x of the cyclic tridiagonal system lower[i] x[i-1] + diagonal[i] x[i] + upper[i]
    x[i+1] = rhs[i], indices mod n (n >= 3), in O(n) by Sherman-Morrison: a closed spline
    through 10 000 waypoints was a dense 1e4 x 1e4 solve (1.6 GB)."""
    n = rhs.size
    gamma = -diagonal[0]
    modified = np.array(diagonal, dtype=float)
    modified[0] -= gamma
    modified[-1] -= lower[0] * upper[-1] / gamma
    x = _thomas(lower, modified, upper, rhs)
    u = np.zeros(n)
    u[0], u[-1] = gamma, upper[-1]
    z = _thomas(lower, modified, upper, u)
    factor = (x[0] + lower[0] * x[-1] / gamma) / (1.0 + z[0] + lower[0] * z[-1] / gamma)
    return np.asarray(x - factor * z, dtype=np.float64)


class WaypointSpline(Trajectory):
    """Closed C2 cubic spline through waypoints [m], traversed at constant speed [m/s].

    The spline is parametrised by chord length u; time maps to arc length s = speed * t and
    s to u through a dense table refined by Newton steps, so |v_traj| = speed everywhere.
    """

    def __init__(self, points: NDArray[np.float64], speed: float) -> None:
        pts = np.asarray(points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 3:
            raise ParameterError('trajectory.waypoints', points, 'needs >= 3 [x, y] points')
        self.points = pts
        self.speed = float(speed)
        chords = np.hypot(*(np.roll(pts, -1, axis=0) - pts).T)
        self.knots = np.concatenate(([0.0], np.cumsum(chords)))    # u_0 .. u_n (u_n = U)
        self.h = chords
        self.second = np.stack([self._periodic_second_derivative(pts[:, j]) for j in (0, 1)],
                               axis=1)
        # arc-length table: s(u) on a dense grid, 5-point Gauss-Legendre per cell
        grid = np.concatenate([np.linspace(self.knots[i], self.knots[i + 1], 65)[:-1]
                               for i in range(len(chords))] + [self.knots[-1:]])
        nodes, weights = np.polynomial.legendre.leggauss(5)
        lo, hi = grid[:-1], grid[1:]
        mid, half = (lo + hi) / 2.0, (hi - lo) / 2.0
        uq = mid[:, None] + half[:, None] * nodes[None, :]
        dx, dy = self._eval(uq.ravel(), 1)
        speed_u = np.hypot(dx, dy).reshape(uq.shape)
        cell = (speed_u * weights[None, :]).sum(axis=1) * half
        self.grid_u = grid
        self.grid_s = np.concatenate(([0.0], np.cumsum(cell)))
        self.length = float(self.grid_s[-1])
        self.period = self.length / self.speed

    def _periodic_second_derivative(self, values: NDArray[np.float64]) -> NDArray[np.float64]:
        """Second derivatives M_i at the knots of the periodic cubic spline (cyclic system)."""
        h = self.h
        h_prev = np.roll(h, 1)
        rhs = 6.0 * ((np.roll(values, -1) - values) / h - (values - np.roll(values, 1)) / h_prev)
        return cyclic_tridiagonal(h_prev, 2.0 * (h_prev + h), h, rhs)

    def _eval(self, u: NDArray[np.float64], order: int) -> Vec:
        """Spline (order 0), first or second derivative w.r.t. u at chord parameters u."""
        total = self.knots[-1]
        u = np.mod(np.asarray(u, dtype=float), total)
        seg = np.clip(np.searchsorted(self.knots, u, side='right') - 1, 0, len(self.h) - 1)
        n = len(self.h)
        h = self.h[seg]
        a = (self.knots[seg + 1] - u) / h
        b = 1.0 - a
        out = []
        for j in (0, 1):
            y0 = self.points[seg, j]
            y1 = self.points[(seg + 1) % n, j]
            m0 = self.second[seg, j]
            m1 = self.second[(seg + 1) % n, j]
            if order == 0:
                val = a * y0 + b * y1 + ((a ** 3 - a) * m0 + (b ** 3 - b) * m1) * h * h / 6.0
            elif order == 1:
                val = ((y1 - y0) / h - (3 * a * a - 1) * h * m0 / 6.0
                       + (3 * b * b - 1) * h * m1 / 6.0)
            else:
                val = a * m0 + b * m1
            out.append(val)
        return out[0], out[1]

    def _param(self, t: Time) -> NDArray[np.float64]:
        """Chord parameter u at time t [s] (arc length s = speed t, Newton-refined)."""
        s = np.mod(self.speed * np.asarray(t, dtype=float), self.length)
        u = np.interp(s, self.grid_s, self.grid_u)
        cell = np.clip(np.searchsorted(self.grid_s, s, side='right') - 1, 0, len(self.grid_s) - 2)
        for _ in range(3):
            # s(u) = s(grid_u[cell]) + integral_{grid_u[cell]}^{u} |P'|, by 5-point Gauss
            lo = self.grid_u[cell]
            nodes, weights = np.polynomial.legendre.leggauss(5)
            mid, half = (lo + u) / 2.0, (u - lo) / 2.0
            uq = mid[..., None] + half[..., None] * nodes
            dx, dy = self._eval(uq, 1)
            s_u = self.grid_s[cell] + (np.hypot(dx, dy) * weights).sum(axis=-1) * half
            dxu, dyu = self._eval(u, 1)
            u = u - (s_u - s) / np.hypot(dxu, dyu)
        return np.asarray(u, dtype=float)

    def position(self, t: Time) -> Vec:
        return self._eval(self._param(t), 0)

    def velocity(self, t: Time) -> Vec:
        dx, dy = self._eval(self._param(t), 1)
        norm = np.hypot(dx, dy)
        return self.speed * dx / norm, self.speed * dy / norm

    def acceleration(self, t: Time) -> Vec:
        u = self._param(t)
        dx, dy = self._eval(u, 1)
        ddx, ddy = self._eval(u, 2)
        norm2 = dx * dx + dy * dy
        du_dt = self.speed / np.sqrt(norm2)
        d2u_dt2 = -self.speed ** 2 * (dx * ddx + dy * ddy) / (norm2 * norm2)
        return ddx * du_dt ** 2 + dx * d2u_dt2, ddy * du_dt ** 2 + dy * d2u_dt2


def make_trajectory(params: TrajectoryParams) -> Trajectory:
    """The trajectory object a :class:`TrajectoryParams` describes (``external`` has none:
    :class:`ParameterError`, the one line a tool that needs x_d prints)."""
    if params.external:
        raise ParameterError('trajectory.type', params.type, 'has no reference x_d: the leader '
                             'is a robot (run leader_relay); a simulation needs one of '
                             'ellipse, circle, lemniscate, waypoints')
    if params.type == 'goals':
        return _goal_path(params)
    cx, cy = (float(v) for v in params.center)
    if params.type == 'ellipse':
        return Ellipse(cx, cy, float(params.semi_axes[0]), float(params.semi_axes[1]),
                       float(params.period))
    if params.type == 'circle':
        return Ellipse(cx, cy, float(params.radius), float(params.radius), float(params.period))
    if params.type == 'lemniscate':
        return Lemniscate(cx, cy, float(params.semi_axes[0]), float(params.semi_axes[1]),
                          float(params.period))
    return WaypointSpline(np.asarray(params.waypoints, dtype=float), params.speed)


@lru_cache(maxsize=8)
def _goal_path(params: TrajectoryParams) -> Trajectory:
    """The reference planned through ``params.goals`` (formation_control.core.reference.goals),
    planned once per distinct params (a scenario is checked, simulated and driven from it)."""
    from formation_control.core.reference.goals import GoalPath
    if params.plan is None:
        raise ParameterError('trajectory.type', params.type, 'a goal list needs the scenario '
                             'to plan within (read the config with the parser)')
    return GoalPath(params.start, params.goals, params.speed, params.plan)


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
