"""The per-slot check (beyond the paper, Remark 3.4): the point each slot traces while the
leader rides on x_d, sampled every tau over one lap, against the speed and direction-rate
limits a follower can meet; and the lap's samples, computed once per reference and kept.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import List, Tuple

import numpy as np
from numpy.typing import NDArray

from formation_control.core.config.scenario import Slot, TrajectoryParams
from formation_control.core.reference.factory import make_trajectory
from formation_control.core.reference.path import (max_speed, min_radius_of_curvature,
                                                   radius_of_curvature, Trajectory)


@dataclass(frozen=True)
class Breach:
    """A stretch of the path where a slot point demands more than the robot has."""

    kind: str            # 'speed' or 'angular_rate'
    t_start: float       # s, within one period of x_d
    t_end: float         # s
    t_peak: float        # s
    value: float         # peak speed [m/s] or |rate| [rad/s]
    limit: float
    slot_x: float        # slot point at the peak [m]
    slot_y: float
    leader_x: float      # x_d at the peak [m]
    leader_y: float


@dataclass(frozen=True)
class SlotCheck:
    """Per-slot numeric check (speed against v_max, direction rate against w_max - Omega_max)."""

    name: str
    radius: float
    angle: float
    max_speed: float
    t_max_speed: float
    speed_limit: float
    max_rate: float
    t_max_rate: float
    rate_limit: float
    breaches: Tuple[Breach, ...]

    @property
    def ok(self) -> bool:
        """True when the slot never breaches."""
        return not self.breaches


@dataclass(frozen=True)
class CurvatureCrossing:
    """A time where the leader's radius of curvature equals the formation size."""

    t: float
    leader_x: float
    leader_y: float


def slot_path(trajectory: Trajectory, slot: Slot, t: NDArray[np.float64]) -> Tuple[
        NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Position [m] and velocity [m/s] of the slot point when the leader rides on x_d with its
    heading psi along the path: P = x_d + R(psi) b, P' = v_d + psi' J R(psi) b."""
    return _slot_path(_LapSamples.of(trajectory, t), slot)


@dataclass(frozen=True)
class _LapSamples:
    """x_d, its velocity [m/s], its heading psi [rad] and heading rate psi' [rad/s] at the
    times ``t`` [s]: what every slot's path is made from (computed once per lap, not per
    slot)."""

    t: NDArray[np.float64]
    xd: NDArray[np.float64]
    yd: NDArray[np.float64]
    vx: NDArray[np.float64]
    vy: NDArray[np.float64]
    cos_psi: NDArray[np.float64]
    sin_psi: NDArray[np.float64]
    psi_rate: NDArray[np.float64]

    @staticmethod
    def of(trajectory: Trajectory, t: NDArray[np.float64]) -> '_LapSamples':
        xd, yd = trajectory.position(t)
        vx, vy = trajectory.velocity(t)
        ax, ay = trajectory.acceleration(t)
        psi = np.arctan2(vy, vx)
        psi_rate = (vx * ay - vy * ax) / np.maximum(vx * vx + vy * vy, 1e-300)
        return _LapSamples(t, xd, yd, vx, vy, np.cos(psi), np.sin(psi), psi_rate)


def _slot_path(lap: _LapSamples, slot: Slot) -> Tuple[
        NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    bx, by = slot.offset
    rx = lap.cos_psi * bx - lap.sin_psi * by
    ry = lap.sin_psi * bx + lap.cos_psi * by
    return lap.xd + rx, lap.yd + ry, lap.vx - lap.psi_rate * ry, lap.vy + lap.psi_rate * rx


def unwrap(angle: NDArray[np.float64]) -> NDArray[np.float64]:
    """``numpy.unwrap(angle)`` [rad], the same bits, with its modulo taken only where a step
    is at least pi (the few places a lap wraps) instead of at every sample."""
    step = np.diff(angle)
    jumps = np.flatnonzero(np.abs(step) >= math.pi)
    out = np.array(angle, dtype=float, copy=True)
    if jumps.size == 0:
        return out
    jump = step[jumps]
    wrapped = np.mod(jump + math.pi, 2.0 * math.pi) - math.pi
    np.copyto(wrapped, math.pi, where=(wrapped == -math.pi) & (jump > 0))
    correction = np.zeros_like(step)
    correction[jumps] = wrapped - jump
    out[1:] = angle[1:] + correction.cumsum()
    return out


def _runs(mask: NDArray[np.bool_]) -> List[Tuple[int, int]]:
    """[start, end] index pairs of the True runs of ``mask``."""
    idx = np.flatnonzero(np.diff(np.concatenate(([0], mask.astype(np.int8), [0]))))
    return [(int(a), int(b) - 1) for a, b in zip(idx[::2], idx[1::2])]


#: A slot point slower than this [m/s] has no direction of motion (the per-slot check's rate is
#: 0 there: a reference through goals comes to rest).
AT_REST = 1e-9


def check_slot(trajectory: Trajectory, name: str, slot: Slot, speed_limit: float,
               rate_limit: float, tau: float) -> SlotCheck:
    """Numeric check of one slot over one period, sampled every ``tau`` [s]."""
    t = np.arange(0.0, trajectory.period + 0.5 * tau, tau)   # one lap, both ends included
    return _check_slot(_LapSamples.of(trajectory, t), name, slot, speed_limit, rate_limit,
                       tau)


def _check_slot(lap: _LapSamples, name: str, slot: Slot, speed_limit: float,
                rate_limit: float, tau: float) -> SlotCheck:
    px, py, pvx, pvy = _slot_path(lap, slot)
    t, xd, yd = lap.t, lap.xd, lap.yd
    speed_all = np.hypot(pvx, pvy)
    speed = speed_all[1:]
    direction = unwrap(np.arctan2(pvy, pvx))
    rate = np.abs(np.diff(direction)) / tau                 # backward difference, as (7)
    at_rest = speed_all < AT_REST                           # no direction (a reference that
    if at_rest.any():                                       # stops: goals)
        rate[at_rest[1:] | at_rest[:-1]] = 0.0
    t, px, py, xd, yd = t[1:], px[1:], py[1:], xd[1:], yd[1:]
    breaches: List[Breach] = []
    for kind, values, limit in (('speed', speed, speed_limit),
                                ('angular_rate', rate, rate_limit)):
        for a, b in _runs(values > limit):
            k = a + int(np.argmax(values[a:b + 1]))
            breaches.append(Breach(kind, float(t[a]), float(t[b]), float(t[k]),
                                   float(values[k]), float(limit), float(px[k]), float(py[k]),
                                   float(xd[k]), float(yd[k])))
    breaches.sort(key=lambda br: br.t_peak)
    ks, kr = int(np.argmax(speed)), int(np.argmax(rate))
    return SlotCheck(name, slot.radius, slot.angle, float(speed[ks]), float(t[ks]), speed_limit,
                     float(rate[kr]), float(t[kr]), rate_limit, tuple(breaches))


@dataclass(frozen=True)
class ReferenceProfile:
    """What the checks read of x_d alone, for one trajectory and sample time: the trajectory,
    |v_traj^sup| [m/s] and R_des^min [m] with their times [s], one lap sampled every tau for
    the slot checks, and the radius of curvature [m] sampled for the crossings (a few are kept:
    a lap of a long, finely sampled reference is large)."""

    trajectory: Trajectory
    v_sup: float
    t_v_sup: float
    r_min: float
    t_r_min: float
    lap: _LapSamples
    crossing_t: NDArray[np.float64]
    crossing_rho: NDArray[np.float64]


@lru_cache(maxsize=1024)
def _slot_check(params: TrajectoryParams, tau: float, name: str, slot: Slot, speed_limit: float,
                rate_limit: float) -> SlotCheck:
    """:func:`check_slot` on the kept :func:`reference_profile`, itself kept: a sweep that
    does not vary the slots or the limits checks each slot once."""
    return _check_slot(reference_profile(params, tau).lap, name, slot, speed_limit, rate_limit,
                       tau)


@lru_cache(maxsize=4)
def reference_profile(params: TrajectoryParams, tau: float) -> ReferenceProfile:
    """The :class:`ReferenceProfile` of ``params`` at ``tau`` [s], computed once and kept (a
    sweep checks thousands of scenarios that share their reference)."""
    return profile_of(make_trajectory(params), tau)


def profile_of(trajectory: Trajectory, tau: float) -> ReferenceProfile:
    """The :class:`ReferenceProfile` of ``trajectory`` at ``tau`` [s] (not kept: a plan
    made while the leader runs)."""
    v_sup, t_v_sup = max_speed(trajectory)
    r_min, t_r_min = min_radius_of_curvature(trajectory)
    lap = _LapSamples.of(trajectory, np.arange(0.0, trajectory.period + 0.5 * tau, tau))
    crossing_t = np.arange(0.0, trajectory.period, tau)
    profile = ReferenceProfile(trajectory, v_sup, t_v_sup, r_min, t_r_min, lap, crossing_t,
                               radius_of_curvature(trajectory, crossing_t))
    for array in (lap.t, lap.xd, lap.yd, lap.vx, lap.vy, lap.cos_psi, lap.sin_psi,
                  lap.psi_rate, crossing_t, profile.crossing_rho):
        array.setflags(write=False)       # shared between calls: nobody may change it
    return profile


def curvature_crossings(trajectory: Trajectory, size: float,
                        tau: float) -> Tuple[CurvatureCrossing, ...]:
    """Times within one period where the radius of curvature of x_d equals ``size`` [m]."""
    t = np.arange(0.0, trajectory.period, tau)
    return _crossings(trajectory, t, radius_of_curvature(trajectory, t), size, tau)


def _crossings(trajectory: Trajectory, t: NDArray[np.float64], rho: NDArray[np.float64],
               size: float, tau: float) -> Tuple[CurvatureCrossing, ...]:
    gap = rho - size
    out = []
    for k in np.flatnonzero(np.sign(gap[:-1]) != np.sign(gap[1:])):
        frac = gap[k] / (gap[k] - gap[k + 1])
        tc = float(t[k] + frac * tau)
        x, y = trajectory.position(tc)
        out.append(CurvatureCrossing(tc, float(x), float(y)))
    return tuple(out)


#: Most samples of one lap of x_d the checks take (every tau): 2e6 is a lap of 20 000 s at
#: tau = 0.01 s, 16 MB an array; a goal 1e4 m away asked for 2e8 (1.1 GB, 10-15 GB at 1e6 m).
MAX_LAP_SAMPLES = 2_000_000


def lap_samples_problem(period: float, tau: float) -> str:
    """Why a lap of ``period`` [s] is too long to check at ``tau`` [s] ('' when it is not),
    said before anything is sampled."""
    if period / tau <= MAX_LAP_SAMPLES:
        return ''
    return (f'one lap of x_d takes {period:.4g} s, {period / tau:.3g} sample times of '
            f'{tau:g} s; the checks sample a lap every tau and take at most '
            f'{MAX_LAP_SAMPLES:.0e}: shorten the path, or raise the speed or the sample time')
