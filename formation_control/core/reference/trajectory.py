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
from typing import Optional, Tuple

import numpy as np
from numpy.typing import NDArray

from formation_control.core.config.errors import ParameterError
from formation_control.core.reference.path import Time, Trajectory, Vec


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


#: Samples of the chord parameter solved at once (bounds the memory of a long lap).
PARAM_BLOCK = 65536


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
        self._last: Optional[Tuple[NDArray[np.float64], NDArray[np.float64]]] = None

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
        """Chord parameter u at time t [s] (arc length s = speed t, Newton-refined), in blocks
        of PARAM_BLOCK samples (a lap of 1.3e6 samples took 1.1 GB at once); the last answer
        is kept, as position, velocity and acceleration ask for the same times in turn."""
        times = np.asarray(t, dtype=float)
        last = self._last
        if last is not None and last[0].shape == times.shape and np.array_equal(last[0], times):
            return last[1]
        flat = times.ravel()
        u = np.empty(flat.size)
        for start in range(0, flat.size, PARAM_BLOCK):
            u[start:start + PARAM_BLOCK] = self._param_block(flat[start:start + PARAM_BLOCK])
        out = u.reshape(times.shape)
        self._last = (times.copy(), out)
        return out

    def _param_block(self, t: NDArray[np.float64]) -> NDArray[np.float64]:
        s = np.mod(self.speed * t, self.length)
        u = np.interp(s, self.grid_s, self.grid_u)
        cell = np.clip(np.searchsorted(self.grid_s, s, side='right') - 1, 0, len(self.grid_s) - 2)
        nodes, weights = np.polynomial.legendre.leggauss(5)
        for _ in range(3):
            # s(u) = s(grid_u[cell]) + integral_{grid_u[cell]}^{u} |P'|, by 5-point Gauss
            lo = self.grid_u[cell]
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
