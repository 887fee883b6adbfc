"""Feasibility planning: conditions (9), (13), (14), (38), (39), the ultimate bounds (21), (22),
(27), (28), and a per-slot check for formations of any shape.

The per-slot check goes beyond the paper (Remark 3.4): it follows the point each slot traces when
the leader rides exactly on x_d(t) with its heading along the path, and compares that point's speed
with v_max and the rate of its direction of motion (what the estimate (7) sees, a backward
difference over tau) with omega_max - Omega_max, the authority left to the feedback term of (12).
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from functools import lru_cache
from typing import Any, Callable, Dict, List, NamedTuple, Optional, Tuple

import numpy as np
from numpy.typing import NDArray

from formation_control.core.control.controller import wrap_to_pi
from formation_control.core.control.slots import slot_goal
from formation_control.core.config.scenario import (DEFAULT_LEADER_HEADING, Scenario, Slot,
                                                    TrajectoryParams)
from formation_control.core.reference.envelope import heading_rate, NAN, slot_speed
from formation_control.core.reference.settle import outside_assumption_1, settle_time_from
from formation_control.core.reference.factory import make_trajectory
from formation_control.core.reference.path import (max_speed, min_radius_of_curvature,
                                                   radius_of_curvature, Trajectory)


@dataclass(frozen=True)
class Condition:
    """One inequality ``lhs relation rhs`` of the paper, evaluated."""

    equation: str
    description: str
    lhs_text: str
    lhs: float
    relation: str
    rhs_text: str
    rhs: float

    @property
    def holds(self) -> bool:
        """True when the inequality holds strictly."""
        return self.lhs > self.rhs if self.relation == '>' else self.lhs < self.rhs


@dataclass(frozen=True)
class UltimateBounds:
    """Ultimate bounds and settle times of Theorem 1 for one robot.

    mu_D, b_D [m] of (20), (21); W(mu_D) [m^2/s] and T_D [s] of (22); mu_e_theta, b_e_theta [rad]
    of (26), (27); U(mu_e_theta) [rad^2/s] and T_e_theta [s] of (28). D0 [m] and e_theta0 [rad]
    are the initial errors the settle times start from (a robot on its goal at t = 0 has
    e_theta0 from the direction its goal moves in, x_d's tangent for the leader); v_traj_sup
    [m/s] the speed of the point the robot tracks. Values are inf/nan where the premises ((9),
    (14)) fail. ``delta_theta`` is that of (5); ``T_D_from_D0`` [s] the settle time T(D0) of
    the comparison system of (19) (formation_control.core.reference.settle), the re-armed
    promise's for a robot that starts inside (5).
    """

    v_traj_sup: float
    mu_D: float
    b_D: float
    W_mu_D: float
    T_D: float
    mu_e_theta: float
    b_e_theta: float
    U_mu_e_theta: float
    T_e_theta: float
    D0: float
    e_theta0: float
    delta_theta: float = math.nan
    T_D_from_D0: float = math.nan

    @property
    def cos_e_theta0(self) -> float:
        """cos e_theta(0), compared with delta_theta by Assumption 1 (5)."""
        return math.cos(self.e_theta0)

    @property
    def inside_assumption_1(self) -> bool:
        """Whether the robot starts inside (5): cos e_theta(0) >= delta_theta."""
        return not outside_assumption_1(self.e_theta0, self.delta_theta)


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


@dataclass(frozen=True)
class FeasibilityReport:
    """Everything ``check_formation`` prints; ``ok`` when every condition and slot holds."""

    v_max: float
    omega_max: float
    v_traj_sup: float
    t_v_traj_sup: float
    r_min: float
    t_r_min: float
    formation_size: Optional[float]
    conditions: Tuple[Condition, ...]
    bounds: Dict[str, UltimateBounds]
    slots: Tuple[SlotCheck, ...]
    curvature_crossings: Tuple[CurvatureCrossing, ...] = field(default=())
    lap_period: float = math.nan   # period of x_d [s]; breach times lie within one lap

    @property
    def ok(self) -> bool:
        """True when all conditions hold and no slot breaches."""
        return all(c.holds for c in self.conditions) and all(s.ok for s in self.slots)

    def to_dict(self) -> Dict[str, Any]:
        """JSON-ready dictionary (conditions carry their ``holds``)."""
        out = asdict(self)
        out['ok'] = self.ok
        for cond, obj in zip(out['conditions'], self.conditions):
            cond['holds'] = obj.holds
        for slot_dict, slot in zip(out['slots'], self.slots):
            slot_dict['ok'] = slot.ok
        return out


# --- the paper's conditions ---------------------------------------------------------------

def condition_speed_ratio(v_max: float, delta_theta: float, v_traj_sup: float) -> Condition:
    """(9): v_max delta_theta^2 / |v_traj^sup| > 1."""
    ratio = v_max * delta_theta ** 2 / v_traj_sup if v_traj_sup > 0 else math.inf
    return Condition('(9)', 'robot faster than the reference', 'v_max delta^2 / |v_sup|', ratio,
                     '>', '1', 1.0)


def condition_eta_v(eta_v: float, omega_max: float, epsilon: float, v_max: float) -> Condition:
    """(13): eta_v < 2 (omega_max - 2 epsilon) / (3 v_max)."""
    return Condition('(13)', 'gain eta_v small enough for |theta_d_hat| < Omega_max', 'eta_v',
                     eta_v, '<', '2 (w_max - 2 eps) / (3 v_max)',
                     2.0 * (omega_max - 2.0 * epsilon) / (3.0 * v_max))


def condition_omega_margin(omega_margin: float, omega_max: float, epsilon: float) -> Condition:
    """(14): Omega_max < omega_max - epsilon."""
    return Condition('(14)', 'margin left for the feedback term', 'Omega_max', omega_margin, '<',
                     'w_max - eps', omega_max - epsilon)


def condition_formation_radius(size: float, r_min: float) -> Condition:
    """(38): R_f < R_des^min."""
    return Condition('(38)', 'formation smaller than the tightest turn', 'R_f', size, '<',
                     'R_des^min', r_min)


def condition_formation_speed(size: float, r_min: float, v_traj_sup: float,
                              v_max: float) -> Condition:
    """(39): |v_traj^sup| (1 + R_f / R_des^min) < v_max."""
    return Condition('(39)', 'outermost robot fast enough', '|v_sup| (1 + R_f / R_min)',
                     v_traj_sup * (1.0 + size / r_min), '<', 'v_max', v_max)


# --- ultimate bounds ----------------------------------------------------------------------

def distance_bound(v_max: float, v_traj_sup: float, eta_v: float, delta_theta: float,
                   zeta: float, initial_distance: float) -> Tuple[float, float, float, float]:
    """(mu_D [m], b_D [m], W(mu_D) [m^2/s], T_D [s]) of (20), (21), (22)."""
    reach = v_max * delta_theta ** 2 - v_traj_sup
    if reach <= 0.0:
        return math.inf, math.inf, 0.0, math.inf
    mu = (1.0 + zeta) * v_traj_sup / (eta_v * reach)                                 # (20)
    bound = math.sqrt((2.0 + zeta) / (2.0 - zeta)) * mu                              # (21)
    w_mu = zeta * v_traj_sup * reach / (v_max * delta_theta ** 2 + v_traj_sup) * mu  # W(mu_D)
    v0, vb = initial_distance ** 2 / 2.0, bound ** 2 / 2.0
    settle = 0.0 if v0 <= vb else ((v0 - vb) / w_mu if w_mu > 0 else math.inf)     # (22)
    return mu, bound, w_mu, settle


def heading_bound(omega_max: float, omega_margin: float, epsilon: float, eta_omega: float,
                  zeta: float, initial_error: float) -> Tuple[float, float, float, float]:
    """(mu_e [rad], b_e [rad], U(mu_e) [rad^2/s], T_e [s]) of (26), (27), (28)."""
    authority = omega_max - omega_margin
    if authority - epsilon <= 0.0:
        return math.inf, math.inf, 0.0, math.inf
    mu = (1.0 + zeta) / (2.0 * eta_omega) * math.log((authority + epsilon)
                                                     / (authority - epsilon))       # (26)
    bound = math.sqrt((2.0 + zeta) / (2.0 - zeta)) * mu                              # (27)
    u_mu = (authority * math.tanh(eta_omega * mu) - epsilon) * mu                    # U(mu)
    v0, vb = initial_error ** 2 / 2.0, bound ** 2 / 2.0
    settle = 0.0 if v0 <= vb else ((v0 - vb) / u_mu if u_mu > 0 else math.inf)     # (28)
    return mu, bound, u_mu, settle


# --- per-slot check -----------------------------------------------------------------------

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


# --- the whole scenario -------------------------------------------------------------------

class _Reference(NamedTuple):
    """What the checks of a scenario take of its reference: |v_traj^sup| [m/s] and R_des^min
    [m] with their times [s] (nan for an envelope), x_d(0) [m], the slot check, the
    curvature crossings and the lap [s]."""

    v_sup: float
    t_v_sup: float
    r_min: float
    t_r_min: float
    start: Tuple[float, float]
    slot_check: Callable[[str, Slot, float, float], SlotCheck]
    crossings: Callable[[float], Tuple[CurvatureCrossing, ...]]
    period: float
    #: the direction [rad] a slot point moves in at t = 0 (nan: at rest, or not known)
    start_direction: Callable[[Slot], float] = lambda slot: NAN


def _sampled_reference(params: TrajectoryParams, tau: float) -> _Reference:
    """A trajectory x_d: its profile (kept), each slot checked along one lap (kept)."""
    return _profile_reference(
        reference_profile(params, tau), tau,
        lambda name, slot, v_max, rate: _slot_check(params, tau, name, slot, v_max, rate))


def _profile_reference(profile: ReferenceProfile, tau: float,
                       slot_check: Callable[[str, Slot, float, float], SlotCheck]
                       ) -> _Reference:
    """The :class:`_Reference` of a sampled ``profile`` with its ``slot_check``."""
    trajectory = profile.trajectory
    x0, y0 = (float(v) for v in trajectory.position(0.0))

    def start_direction(slot: Slot) -> float:
        _, _, pvx, pvy = _slot_path(profile.lap, slot)
        return (float(math.atan2(pvy[0], pvx[0])) if math.hypot(pvx[0], pvy[0]) >= AT_REST
                else NAN)

    return _Reference(
        profile.v_sup, profile.t_v_sup, profile.r_min, profile.t_r_min, (x0, y0), slot_check,
        lambda size: _crossings(trajectory, profile.crossing_t, profile.crossing_rho, size,
                                tau),
        trajectory.period, start_direction)


def _envelope_reference(params: TrajectoryParams) -> _Reference:
    """An external leader's envelope (formation_control.core.reference.envelope): the worst
    steady turn stands for the whole lap."""
    v_leader, rho = params.max_speed, params.min_turn_radius

    def check(name: str, slot: Slot, speed_limit: float, rate_limit: float) -> SlotCheck:
        speed, rate = slot_speed(v_leader, rho, slot), heading_rate(v_leader, rho)
        bx, by = slot.offset
        breaches = tuple(Breach(kind, NAN, NAN, NAN, value, limit, bx, by, 0.0, 0.0)
                         for kind, value, limit in (('speed', speed, speed_limit),
                                                    ('angular_rate', rate, rate_limit))
                         if value > limit)
        return SlotCheck(name, slot.radius, slot.angle, speed, NAN, speed_limit, rate, NAN,
                         rate_limit, breaches)

    return _Reference(v_leader, NAN, rho, NAN, params.center, check, lambda size: (), NAN)


def _planned_reference(trajectory: Trajectory, tau: float) -> _Reference:
    """A reference planned while the leader runs (nothing kept)."""
    profile = profile_of(trajectory, tau)
    return _profile_reference(
        profile, tau,
        lambda name, slot, v_max, rate: _check_slot(profile.lap, name, slot, v_max, rate, tau))


def check_scenario(scenario: Scenario,
                   trajectory: Optional[Trajectory] = None) -> FeasibilityReport:
    """Evaluate every condition, the bounds per robot and the per-slot check of a scenario (on
    its trajectory x_d, on its leader's envelope when the leader is a robot, or on
    ``trajectory``: a plan made while the leader runs)."""
    robot, ctrl, feas = scenario.robot, scenario.controller, scenario.feasibility
    reference = (_planned_reference(trajectory, ctrl.sample_time) if trajectory is not None
                 else _envelope_reference(scenario.trajectory) if scenario.trajectory.external
                 else _sampled_reference(scenario.trajectory, ctrl.sample_time))
    v_sup, r_min = reference.v_sup, reference.r_min
    v_max, omega_max = robot.v_max, robot.omega_max
    conditions = [condition_speed_ratio(v_max, feas.delta_theta, v_sup),
                  condition_eta_v(ctrl.eta_v, omega_max, ctrl.epsilon, v_max),
                  condition_omega_margin(ctrl.omega_margin, omega_max, ctrl.epsilon)]
    formation = scenario.formation
    size = formation.size if formation is not None else None
    if size is not None:
        conditions += [condition_formation_radius(size, r_min),
                       condition_formation_speed(size, r_min, v_sup, v_max)]

    x0, y0 = reference.start
    leader_pose = scenario.leader_initial_pose or (x0, y0, DEFAULT_LEADER_HEADING)
    rate_limit = omega_max - ctrl.omega_margin
    slots = [reference.slot_check('leader', Slot(0.0, 0.0), v_max, rate_limit)]
    starts = [_start_error((x0, y0), leader_pose, reference.start_direction(Slot(0.0, 0.0)))]
    if formation is not None:
        for name, slot, pose in zip(formation.followers, formation.slots,
                                    formation.initial_poses):
            slots.append(reference.slot_check(name, slot, v_max, rate_limit))
            goal = slot_goal(leader_pose[0], leader_pose[1], leader_pose[2], slot.radius,
                             slot.angle)
            starts.append(_start_error(goal, pose, reference.start_direction(slot)))
    bounds: Dict[str, UltimateBounds] = {}
    for check, (d0, e0) in zip(slots, starts):
        mu_d, b_d, w_mu, t_d = distance_bound(v_max, check.max_speed, ctrl.eta_v,
                                              feas.delta_theta, feas.zeta, d0)
        mu_e, b_e, u_mu, t_e = heading_bound(omega_max, ctrl.omega_margin, ctrl.epsilon,
                                             ctrl.eta_omega, feas.zeta, e0)
        bounds[check.name] = UltimateBounds(
            check.max_speed, mu_d, b_d, w_mu, t_d, mu_e, b_e, u_mu, t_e, d0, e0,
            feas.delta_theta, settle_time_from(d0, v_max, check.max_speed, ctrl.eta_v,
                                               feas.delta_theta, b_d))
    crossings = reference.crossings(size) if size else ()
    return FeasibilityReport(v_max, omega_max, v_sup, reference.t_v_sup, r_min,
                             reference.t_r_min, size, tuple(conditions), bounds, tuple(slots),
                             crossings, reference.period)


def _start_error(goal: Tuple[float, float], pose: Tuple[float, ...],
                 goal_direction: float) -> Tuple[float, float]:
    """(D(0) [m], e_theta(0) [rad] in (-pi, pi]) of a robot at ``pose`` towards ``goal``. On
    its goal (D = 0, where (4) has no direction) e_theta(0) is taken from the direction the
    goal moves in (x_d's tangent for the leader; 0 where the goal is at rest): the heading
    error the robot meets on its first step."""
    dist = math.hypot(goal[0] - pose[0], goal[1] - pose[1])
    if dist > 0.0:
        direction = math.atan2(goal[1] - pose[1], goal[0] - pose[0])
    elif math.isfinite(goal_direction):
        direction = goal_direction
    else:
        return dist, 0.0
    return dist, float(wrap_to_pi(direction - pose[2]))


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


def plan_failures(scenario: Scenario, trajectory: Trajectory) -> str:
    """What fails of ``scenario`` on a plan made while the leader runs ('' when nothing): the
    conditions and the slots, as check_formation names them; a plan too long to check."""
    too_long = lap_samples_problem(trajectory.period, scenario.controller.sample_time)
    if too_long:
        return too_long
    report = check_scenario(scenario, trajectory)
    failed = [c.equation for c in report.conditions if not c.holds]
    failed += [f'slot {s.name}' for s in report.slots if not s.ok]
    return ', '.join(failed)
