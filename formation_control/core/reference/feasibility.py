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
from typing import Any, Callable, Dict, NamedTuple, Optional, Tuple


from formation_control.core.control.controller import wrap_to_pi
from formation_control.core.control.slots import slot_goal
from formation_control.core.config.scenario import (DEFAULT_LEADER_HEADING, Scenario, Slot,
                                                    TrajectoryParams)
from formation_control.core.reference.envelope import heading_rate, NAN, slot_speed
from formation_control.core.reference.settle import settle_time_from
from formation_control.core.reference.path import Trajectory
from formation_control.core.reference.conditions import (Condition, UltimateBounds,
                                                         condition_eta_v,
                                                         condition_formation_radius,
                                                         condition_formation_speed,
                                                         condition_omega_margin,
                                                         condition_speed_ratio, distance_bound,
                                                         heading_bound)
from formation_control.core.reference.slot_check import (AT_REST, Breach, CurvatureCrossing,
                                                         MAX_LAP_SAMPLES, ReferenceProfile,
                                                         SlotCheck, _check_slot, _crossings,
                                                         _slot_check, _slot_path, check_slot,
                                                         curvature_crossings, lap_samples_problem,
                                                         profile_of, reference_profile, slot_path,
                                                         unwrap)

#: The whole check of a scenario, with the conditions and the per-slot check it is made of.
__all__ = ['AT_REST', 'Breach', 'Condition', 'CurvatureCrossing', 'FeasibilityReport',
           'MAX_LAP_SAMPLES', 'ReferenceProfile', 'SlotCheck', 'UltimateBounds', 'check_scenario',
           'check_slot', 'condition_eta_v', 'condition_formation_radius',
           'condition_formation_speed', 'condition_omega_margin', 'condition_speed_ratio',
           'curvature_crossings', 'distance_bound', 'heading_bound', 'lap_samples_problem',
           'plan_failures', 'profile_of', 'reference_profile', 'slot_path', 'unwrap']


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
