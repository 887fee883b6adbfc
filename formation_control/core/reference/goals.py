"""A reference through goals (``trajectory.type: goals``): from the leader's pose through the
goals in order, C2, ending at the last goal at rest, at a speed and curvature the formation can
follow. The same code plans offline (check_formation, simulate, a sweep) and in the virtual
leader (a goal list from the config, goals received live), so a lockstep run equals
``simulate`` of the same config.

The path is a quintic Hermite spline: one segment per goal, each knot with a position, a unit
heading (the start: the leader's heading; a goal between two others: the direction from the one
before to the one after; the last goal: as a circular arc from the knot before would reach it)
and zero curvature
(the start: the curvature of the reference it replaces), so position, heading and curvature are
continuous. A segment whose tightest turn is below R_min = PLAN_RADIUS_FACTOR R_f ((38) with a
margin) is widened (longer tangents) until it is not, or the plan is refused.

The speed along it, v(s) [m/s], is the largest that keeps, at every point,

- v <= ``speed``, (9) and (39) with a margin: v <= 0.95 v_max delta^2 and
  v (1 + R_f / R_des^min) <= 0.95 v_max;
- the leader's turn rate v kappa and every slot point's direction rate v (kappa + kappa'
  b_x / f^2) within 0.8 (w_max - Omega_max) (f = |(1 - kappa b_y, kappa b_x)|, b the slot in
  the leader frame), and every slot point's speed v f within 0.9 v_max delta^2: the per-slot
  check of check_formation, exactly;
- |dv/dt| <= ACCELERATION_FACTOR v_max per second, from the start speed to rest at the end,

smoothed so the acceleration is continuous (position C2 in time). The plan says where it slowed
down or widened a turn (:attr:`GoalPath.notes`).
"""
from __future__ import annotations

import math
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np
from numpy.typing import NDArray

from formation_control.core.config.scenario import PlanLimits
from formation_control.core.reference.hermite import knot_headings, QuinticSegment, SAME_POINT
from formation_control.core.reference.path import Time, Trajectory, Vec

#: (38) with a margin: the planned path turns no tighter than this many R_f.
PLAN_RADIUS_FACTOR = 1.5
#: Largest |dv/dt| of the planned speed, as a fraction of v_max per second [1/s].
ACCELERATION_FACTOR = 0.25
#: The speed [fraction of the cruise speed] below which the time along the path is counted at
#: this speed (only the very first and last samples, at rest, are that slow).
CREEP_FRACTION = 1e-6
#: Tangent lengths tried per segment, as multiples of its chord (1 first: the plain spline).
TANGENT_SCALES = (1.0, 1.25, 1.5, 2.0, 2.5, 3.0, 0.8)
#: Arc-length step of the speed profile [m] (finer for short paths).
PROFILE_STEP = 0.002
#: Most samples of the speed profile.
MAX_PROFILE_SAMPLES = 400_000
#: The smallest turn radius [m] of a path that turns about towards a goal behind the leader.
TURN_ABOUT_RADIUS = 0.5


class GoalPath(Trajectory):
    """The planned reference x_d(t) through ``goals`` [m] from ``start`` (x, y [m], heading
    [rad]) at up to ``speed`` [m/s] within ``limits``; ``start_speed`` [m/s] and
    ``start_curvature`` [1/m] continue a reference it replaces. ``period`` is the arrival time
    at the last goal [s] (the checks look at [0, period]); after it x_d rests there.
    ``problem`` says why the formation cannot follow it (None: it can), ``notes`` what the
    planner changed to keep it feasible."""

    def __init__(self, start: Tuple[float, float, float], goals: Sequence[Tuple[float, float]],
                 speed: float, limits: PlanLimits, start_speed: float = 0.0,
                 start_curvature: float = 0.0) -> None:
        self.start, self.speed, self.limits = start, float(speed), limits
        self.notes: List[str] = []
        self.problem: Optional[str] = None
        points = [np.array(start[:2], dtype=float)]
        for k, goal in enumerate(goals):
            if float(np.hypot(goal[0] - points[-1][0], goal[1] - points[-1][1])) < SAME_POINT:
                self.notes.append(f'goal {k + 1} is where the path already is: skipped')
                continue
            points.append(np.array(goal, dtype=float))
        self.r_min_allowed = PLAN_RADIUS_FACTOR * limits.formation_size
        #: the goal (1-based) each knot is, 0 for the start and for points the planner added
        self.knot_goal = [0] + list(range(1, len(points)))
        self.fixed: Dict[int, NDArray[np.float64]] = {}
        self.points = self._turn_about(np.array(points), start[2])
        if len(points) == 1:                     # no goal: hold the start pose
            self._hold()
            return
        self.segments = self._segments(start[2], start_curvature)
        self._arc_length()
        self._profile(start_speed)

    # --- geometry ---------------------------------------------------------------------------
    def _turn_about(self, points: NDArray[np.float64], heading: float) -> NDArray[np.float64]:
        """A first goal behind the leader (more than 90 degrees off its heading): the path
        first turns about on a half circle to that side (through its quarter and its end)."""
        if len(points) < 2:
            return points
        d = np.array([math.cos(heading), math.sin(heading)])
        n = np.array([-d[1], d[0]])
        chord = points[1] - points[0]
        if float(np.dot(chord, d)) >= 0.0:
            return points
        side = 1.0 if float(np.dot(chord, n)) >= 0.0 else -1.0
        radius = max(1.2 * self.r_min_allowed, TURN_ABOUT_RADIUS)
        quarter = points[0] + radius * (d + side * n)
        half = points[0] + 2.0 * radius * side * n
        self.fixed = {1: side * n, 2: -d}
        self.knot_goal = [0, 0, 0] + self.knot_goal[1:]
        self.notes.append(f'the first goal is behind the leader: the path turns about on a '
                          f'{radius:.3g} m half circle through ({half[0]:.3g}, {half[1]:.3g}) '
                          'first')
        return np.vstack((points[:1], quarter[None, :], half[None, :], points[1:]))

    def _note(self, line: str) -> None:
        if line not in self.notes:
            self.notes.append(line)

    def _segments(self, heading: float, kappa0: float) -> List[QuinticSegment]:
        headings = knot_headings(self.points, heading, self.fixed)
        u = np.linspace(0.0, 1.0, 257)
        out = []
        for i in range(len(self.points) - 1):
            best: Optional[Tuple[float, QuinticSegment, float]] = None
            for scale in TANGENT_SCALES:
                seg = QuinticSegment(self.points[i], headings[i], self.points[i + 1],
                                     headings[i + 1], scale, kappa0 if i == 0 else 0.0)
                radius = 1.0 / max(float(np.max(np.abs(seg.curvature(u)))), 1e-12)
                d1 = seg.at(u, 1)
                if float(np.min(np.hypot(d1[:, 0], d1[:, 1]))) < 0.05 * float(
                        np.hypot(*(self.points[i + 1] - self.points[i]))):
                    radius = 0.0               # it stops and turns back on itself
                if best is None or radius > best[2]:
                    best = (scale, seg, radius)
                if radius >= self.r_min_allowed:
                    best = (scale, seg, radius)
                    break
            assert best is not None
            scale, seg, radius = best
            goal = self.knot_goal[i + 1]
            where = ('the last goal' if i + 1 == len(self.points) - 1 else
                     f'goal {goal}' if goal else 'the turn about')
            if radius <= self.limits.formation_size:
                self.problem = self.problem or (
                    f'the way to {where} turns on a radius of {radius:.3g} m at best, not more '
                    f'than R_f = {self.limits.formation_size:g} m ((38): the formation is wider '
                    'than the turn)')
            elif radius < self.r_min_allowed:
                self._note(f'the way to {where} turns on a radius of {radius:.3g} m at best, '
                           f'within the {PLAN_RADIUS_FACTOR:g} R_f margin of (38)')
            elif scale != 1.0:
                self._note(f'widened the turn on the way to {where} (tangents x{scale:g}, '
                           f'radius >= {radius:.3g} m, (38) needs > '
                           f'{self.limits.formation_size:g} m)')
            out.append(seg)
        return out

    def _arc_length(self) -> None:
        """A dense table of (segment, u) against arc length s [m], and the curvature there."""
        chord = float(np.sum(np.hypot(*np.diff(self.points, axis=0).T)))
        per_segment = int(min(max(64, math.ceil(chord / PROFILE_STEP / len(self.segments))),
                              MAX_PROFILE_SAMPLES // len(self.segments)))
        u = np.linspace(0.0, 1.0, per_segment + 1)
        lengths, kappas, us, index = [], [], [], []
        for k, seg in enumerate(self.segments):
            d1 = seg.at(u, 1)
            speed_u = np.hypot(d1[:, 0], d1[:, 1])
            cell = 0.5 * (speed_u[1:] + speed_u[:-1]) * np.diff(u)
            lengths.append(np.concatenate(([0.0], np.cumsum(cell))))
            kappas.append(seg.curvature(u))
            us.append(u)
            index.append(np.full(u.size, k))
        offsets = np.concatenate(([0.0], np.cumsum([ln[-1] for ln in lengths])))
        keep = [slice(None)] + [slice(1, None)] * (len(lengths) - 1)   # joints once
        self.s = np.concatenate([ln[k] + offsets[i]
                                 for i, (ln, k) in enumerate(zip(lengths, keep))])
        self.u = np.concatenate([uu[k] for uu, k in zip(us, keep)])
        self.seg = np.concatenate([ix[k] for ix, k in zip(index, keep)])
        self.seg[-1] = len(self.segments) - 1
        self.kappa = np.concatenate([kk[k] for kk, k in zip(kappas, keep)])
        self.length = float(self.s[-1])

    # --- speed --------------------------------------------------------------------------------
    def _limit(self) -> Tuple[NDArray[np.float64], List[str]]:
        """The largest speed [m/s] at each profile sample, and what binds where it is lowest."""
        lim = self.limits
        kappa = self.kappa
        dkappa = np.gradient(kappa, self.s)
        rate = 0.8 * lim.rate_limit
        reach = lim.v_max * lim.delta_theta ** 2
        r_min = 1.0 / max(float(np.max(np.abs(kappa))), 1e-12)
        caps = [(self.speed, 'the asked speed'), (0.95 * reach, '(9)')]
        if lim.formation_size > 0:
            caps.append((0.95 * lim.v_max / (1.0 + lim.formation_size / r_min), '(39)'))
        cap, why = min(caps)
        limit = np.full(kappa.shape, cap)
        reasons = [why]
        with np.errstate(divide='ignore', invalid='ignore'):
            bounds = [(rate / np.abs(kappa), 'the leader\'s turn rate')]
            for k, (bx, by) in enumerate(lim.slots):
                f2 = (1.0 - kappa * by) ** 2 + (kappa * bx) ** 2
                bounds.append((0.9 * reach / np.sqrt(f2), f'the speed of slot {k + 1}'))
                bounds.append((rate / np.abs(kappa + dkappa * bx / f2),
                               f'the direction rate of slot {k + 1}'))
        for bound, name in bounds:
            bound = np.where(np.isfinite(bound), bound, np.inf)
            if float(np.min(bound)) < float(np.min(limit)):
                reasons.append(name)
            limit = np.minimum(limit, bound)
        return limit, reasons

    def _profile(self, start_speed: float) -> None:
        """v(s): the limit, the acceleration bound both ways, smoothed, and the ramps from and
        to rest; then t(s)."""
        limit, reasons = self._limit()
        accel = ACCELERATION_FACTOR * self.limits.v_max
        ds = np.diff(self.s)
        v2 = limit ** 2
        forward = np.empty_like(v2)
        # a replanned reference keeps its speed; one from rest starts on the ramp below
        forward[0] = start_speed ** 2 if start_speed > 0 else v2[0]
        for i in range(1, v2.size):
            forward[i] = min(v2[i], forward[i - 1] + 2.0 * accel * ds[i - 1])
        backward = forward.copy()
        for i in range(v2.size - 2, -1, -1):
            backward[i] = min(backward[i], backward[i + 1] + 2.0 * accel * ds[i])
        smoothed = _smooth(backward, self.s, max(0.5 * self.speed ** 2 / accel,
                                                 5.0 * PROFILE_STEP))
        top2 = float(np.max(smoothed))
        reach = RAMP_SLOPE * 0.5 * top2 / accel      # the ramps' length: |dv/dt| <= accel
        smoothed *= _ramp((self.length - self.s) / reach)        # to rest at the last goal
        if start_speed > 0:
            # the start speed exactly (a replanned reference continues the one it replaces)
            width = max(0.25 * self.speed ** 2 / accel, 5.0 * PROFILE_STEP)
            blend = np.clip(1.0 - self.s / width, 0.0, 1.0)
            smoothed += (start_speed ** 2 - smoothed[0]) * blend
        else:
            smoothed *= _ramp(self.s / reach)                    # from rest
        self.v = np.sqrt(np.maximum(smoothed, 0.0))
        top = float(np.max(self.v))
        if top < 0.999 * self.speed:
            self.notes.append(f'top speed {top:.4g} m/s instead of {self.speed:g} m/s, held '
                              f'down by {", ".join(dict.fromkeys(reasons))}')
        moving = np.maximum(self.v, CREEP_FRACTION * self.speed)
        self.t = np.concatenate(([0.0], np.cumsum(2.0 * ds / (moving[1:] + moving[:-1]))))
        self.moving = moving
        # d2s/dt2 = d(v^2 / 2)/ds at the samples (what makes s(t) C2)
        self.accel = np.gradient(0.5 * moving ** 2, self.s)
        self.period = float(self.t[-1])

    def _hold(self) -> None:
        self.segments = []
        self.s = self.t = np.zeros(1)
        self.length = 0.0
        self.period = HOLD_PERIOD

    # --- x_d(t) ----------------------------------------------------------------------------
    def _state(self, t: Time) -> Tuple[NDArray[np.float64], ...]:
        """Arc length s [m], speed ds/dt [m/s] and its rate [m/s^2], segment and u at t."""
        tt = np.atleast_1d(np.asarray(t, dtype=float))
        k = np.clip(np.searchsorted(self.t, tt, side='right') - 1, 0, self.t.size - 2)
        h = self.t[k + 1] - self.t[k]
        x = np.clip((tt - self.t[k]) / h, 0.0, 1.0)
        # quintic Hermite of s(t) with ds/dt and d2s/dt2 at the samples: s C2 in t
        p0, p1 = self.s[k], self.s[k + 1]
        v0, v1 = self.moving[k] * h, self.moving[k + 1] * h
        a0, a1 = self.accel[k] * h * h, self.accel[k + 1] * h * h
        c3 = -10 * p0 - 6 * v0 - 1.5 * a0 + 0.5 * a1 - 4 * v1 + 10 * p1
        c4 = 15 * p0 + 8 * v0 + 1.5 * a0 - a1 + 7 * v1 - 15 * p1
        c5 = -6 * p0 - 3 * v0 - 0.5 * a0 + 0.5 * a1 - 3 * v1 + 6 * p1
        s = ((((c5 * x + c4) * x + c3) * x + 0.5 * a0) * x + v0) * x + p0
        ds = ((((5 * c5 * x + 4 * c4) * x + 3 * c3) * x + a0) * x + v0) / h
        dds = (((20 * c5 * x + 12 * c4) * x + 6 * c3) * x + a0) / (h * h)
        done = tt >= self.period
        ds = np.where(done, 0.0, ds)
        dds = np.where(done, 0.0, dds)
        s = np.where(done, self.length, s)
        before = tt <= 0.0
        s = np.where(before, 0.0, s)
        seg = np.clip(np.searchsorted(self.s, s, side='right') - 1, 0, self.s.size - 2)
        frac = (s - self.s[seg]) / np.maximum(self.s[seg + 1] - self.s[seg], 1e-300)
        index = self.seg[seg + 1]
        u0 = np.where(self.seg[seg] == index, self.u[seg], 0.0)
        u = u0 + frac * (self.u[seg + 1] - u0)
        return s, ds, dds, index, u

    def _eval(self, t: Time, order: int) -> Vec:
        scalar = np.ndim(t) == 0
        if not self.segments:
            zero = np.zeros(np.atleast_1d(np.asarray(t, dtype=float)).shape)
            x = zero + (self.start[0] if order == 0 else 0.0)
            y = zero + (self.start[1] if order == 0 else 0.0)
            return (x[0], y[0]) if scalar else (x, y)
        _, ds, dds, index, u = self._state(t)
        out = np.empty((u.size, 2))
        for k, seg in enumerate(self.segments):
            mask = index == k
            if not mask.any():
                continue
            uu = u[mask]
            p = seg.at(uu, 0)
            if order == 0:
                out[mask] = p
                continue
            d1 = seg.at(uu, 1)
            norm = np.hypot(d1[:, 0], d1[:, 1])[:, None]
            tangent = d1 / norm
            if order == 1:
                out[mask] = tangent * ds[mask][:, None]
                continue
            kappa = seg.curvature(uu)[:, None]
            normal = np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)
            out[mask] = (tangent * dds[mask][:, None]
                         + normal * kappa * (ds[mask] ** 2)[:, None])
        return (out[0, 0], out[0, 1]) if scalar else (out[:, 0], out[:, 1])

    def position(self, t: Time) -> Vec:
        return self._eval(t, 0)

    def velocity(self, t: Time) -> Vec:
        return self._eval(t, 1)

    def acceleration(self, t: Time) -> Vec:
        return self._eval(t, 2)

    def heading(self, t: Time) -> NDArray[np.float64]:
        """The direction of the path [rad] (also at rest: the way the leader faces)."""
        if not self.segments:
            return np.full(np.shape(np.asarray(t, dtype=float)), self.start[2])
        _, _, _, index, u = self._state(t)
        out = np.empty(u.size)
        for k, seg in enumerate(self.segments):
            mask = index == k
            if mask.any():
                d1 = seg.at(u[mask], 1)
                out[mask] = np.arctan2(d1[:, 1], d1[:, 0])
        return out[0] if np.ndim(t) == 0 else out

    def state_at(self, t: float) -> Tuple[float, float, float, float, float]:
        """(x [m], y [m], heading [rad], speed [m/s], curvature [1/m]) of x_d at ``t`` [s]:
        where a replanned reference starts."""
        x, y = (float(v) for v in self.position(t))
        heading = float(self.heading(t))
        if not self.segments:
            return x, y, heading, 0.0, 0.0
        _, ds, _, index, u = self._state(t)
        kappa = float(self.segments[int(index[0])].curvature(u)[0])
        return x, y, heading, float(ds[0]), kappa


#: How long the checks look at a reference that holds its start pose (no goal) [s].
HOLD_PERIOD = 10.0


#: The steepest slope of :func:`_ramp` (its acceleration is RAMP_SLOPE v^2 / (2 reach)).
RAMP_SLOPE = 1.43


def _ramp(x: NDArray[np.float64]) -> NDArray[np.float64]:
    """From rest to full speed over x in [0, 1], as a fraction of v^2: 1 - (1 - x^(4/3))^2,
    slope zero at 1 and v^2 ~ x^(4/3) at 0, so the time to or from rest is finite and the
    acceleration continuous (zero at rest)."""
    y = np.clip(x, 0.0, 1.0) ** (4.0 / 3.0)
    return np.asarray(1.0 - (1.0 - y) ** 2)


def _smooth(values: NDArray[np.float64], s: NDArray[np.float64],
            width: float) -> NDArray[np.float64]:
    """A moving minimum then a moving average over ``width`` [m] of arc length: never above
    ``values``, and continuous in slope."""
    step = float(np.median(np.diff(s))) if s.size > 1 else 1.0
    half = max(1, int(round(0.5 * width / step)))
    padded = np.concatenate((np.full(half, values[0]), values, np.full(half, values[-1])))
    windows = np.lib.stride_tricks.sliding_window_view(padded, 2 * half + 1)
    eroded = windows.min(axis=1)
    padded = np.concatenate((np.full(half, eroded[0]), eroded, np.full(half, eroded[-1])))
    kernel = np.ones(2 * half + 1) / (2 * half + 1)
    return np.asarray(np.convolve(padded, kernel, mode='valid'))
