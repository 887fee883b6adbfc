"""Offline simulator with the exact discrete step of the lockstep contract.

Robot 0 of a scenario is the virtual leader tracking x_d(t_k); each follower tracks its slot
B_i(t_k) of (36) computed from the leader pose at t_k. All robots compute their command from the
poses at t_k, then all advance with the exact step of (34). The same scalar functions the ROS nodes
call are compiled into one numba kernel, vectorised over robots and over a batch of scenarios
(concatenated robot sets sharing tau and the horizon); :func:`simulate_reference` runs them in a
plain Python loop (the baseline of ``benchmarks/sim_speed.py`` and a cross-check in the tests).
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np
from numpy.typing import NDArray

from formation_control.core._jit import drop_stale_cache, register_jitables
from formation_control.core.control.controller import (SINGULAR_DISTANCE, theta_d_rate_bound,
                                                       tracking_command)
from formation_control.core.inputs.episodes import Episode, episodes_of, LimitSummary
from formation_control.core.reference.feasibility import FeasibilityReport, check_scenario
from formation_control.core.control.slots import slot_goal
from formation_control.core.control.kinematics import clamp_wheels, unicycle_step
from formation_control.core.config.errors import ParameterError
from formation_control.core.config.parser import MAX_STEPS
from formation_control.core.config.scenario import (DEFAULT_LEADER_HEADING, Scenario,
                                                    TrajectoryParams)
from formation_control.core.control.safety import safety_filter, wire_heading
from formation_control.core.control.separation import SeparationReport, separation_report
from formation_control.core.reference.settle import outside_assumption_1, settle_time_from
from formation_control.core.reference.factory import make_trajectory

import numba
from numba import njit, prange


#: The modules whose functions the kernels inline (their change must recompile the kernels).
KERNEL_SOURCES = ('simulation/simulator.py', 'control/controller.py', 'control/kinematics.py',
                  'control/slots.py', 'control/safety.py', 'inputs/stamps.py',
                  'reference/settle.py', '_jit.py')
drop_stale_cache(__file__, 'simulator.', KERNEL_SOURCES)
register_jitables()                # the kernels inline the core's scalar functions

#: Columns of the recorded history, in order (units: m, m, rad, m/s, rad/s, m/s, rad/s, m, rad,
#: rad/s, rad/s, flag). ``*_cmd`` are before the wheel clamp; wheel speeds are the commanded ones.
COLUMNS = ('x', 'y', 'theta', 'v_cmd', 'omega_cmd', 'v', 'omega', 'D', 'e_theta',
           'wheel_right', 'wheel_left', 'saturated')
_NCOL = len(COLUMNS)
#: Per-robot statistics the kernel accumulates, in order.
STATS = ('max_abs_v', 'max_abs_omega_cmd', 'omega_violation_steps', 'omega_violation_episodes',
         'first_omega_violation_step', 'saturation_steps', 'max_D_after_settle',
         'last_step_D_above_bound', 'last_step_e_theta_above_bound', 'final_D', 'final_e_theta',
         'safety_active_steps', 'min_separation', 'last_step_outside_5', 'T_D_rearmed',
         'last_step_D_above_after_rearmed', 'e_theta_armed_step', 'max_D_after_rearmed')
#: Columns of a robot's collision-avoidance row: enabled (0/1), r [m], l [m], gamma [1/s],
#: sensing range [m] (see :class:`formation_control.core.config.scenario.SafetyParams`).
SAFETY_COLUMNS = ('enabled', 'robot_radius', 'lookahead', 'gamma', 'sensing_range')
_NSTAT = len(STATS)


#: Each stat's column in ``stats`` (the kernels index by these; Python code by name).
(_MAX_ABS_V, _MAX_ABS_OMEGA_CMD, _VIOLATION_STEPS, _VIOLATION_EPISODES, _FIRST_VIOLATION,
 _SATURATION_STEPS, _MAX_D_AFTER_SETTLE, _LAST_D_ABOVE, _LAST_E_THETA_ABOVE, _FINAL_D,
 _FINAL_E_THETA, _SAFETY_ACTIVE, _MIN_SEPARATION, _LAST_OUTSIDE_5, _T_D_REARMED,
 _LAST_D_ABOVE_REARMED, _E_THETA_ARMED, _MAX_D_REARMED) = range(len(STATS))
#: Columns of a robot's row of ``promise``: delta_theta of (5), |v_traj^sup| [m/s] of the
#: point it tracks (the re-armed settle time, :mod:`formation_control.core.reference.settle`),
#: U(mu_e_theta) [rad^2/s] of (26) (T_e_theta of a robot that starts on its goal).
PROMISE_COLUMNS = ('delta_theta', 'v_traj_sup', 'U_mu_e_theta')


@njit(cache=True, nogil=True)
def _command(k: int, i: int, first: int, last: int, state: NDArray[np.float64],
             memory: NDArray[np.float64], leader_of: NDArray[np.int64],
             slot_r: NDArray[np.float64], slot_a: NDArray[np.float64],
             ref_row: NDArray[np.int64], ref_x: NDArray[np.float64], ref_y: NDArray[np.float64],
             robot: NDArray[np.float64], tau: float, safety: NDArray[np.float64],
             neighbours: NDArray[np.float64],
             stats: NDArray[np.float64]) -> Tuple[float, float, float, float]:
    """Robot ``i``'s command at t_k from the poses at t_k: (v_cmd [m/s], omega_cmd [rad/s], D
    [m], e_theta [rad]); the estimate (7) carried in ``memory``; through the barrier filter
    when its safety row says so (counted in ``safety_active_steps``)."""
    lead = leader_of[i]
    if lead < 0:
        gx = ref_x[ref_row[i], k]
        gy = ref_y[ref_row[i], k]
    else:
        gx, gy = slot_goal(state[lead, 0], state[lead, 1], state[lead, 2], slot_r[i],
                           slot_a[i])
    v_cmd, w_cmd, dist, e_th, th_d, _ = tracking_command(
        gx, gy, state[i, 0], state[i, 1], state[i, 2], memory[i], robot[i, 3],
        robot[i, 4], robot[i, 5], robot[i, 6], robot[i, 7], tau, robot[i, 8])
    memory[i] = th_d
    if lead >= 0 and safety[i, 0] > 0.0:
        m = 0
        for j in range(first, last):
            if j != i and leader_of[j] == lead:
                neighbours[m, 0] = state[j, 0]
                neighbours[m, 1] = state[j, 1]
                neighbours[m, 2] = wire_heading(state[j, 2])
                m += 1
        v_safe, w_safe, _, _ = safety_filter(
            v_cmd, w_cmd, state[i, 0], state[i, 1], wire_heading(state[i, 2]),
            neighbours, m,
            safety[i, 1], safety[i, 2], safety[i, 3], safety[i, 4], robot[i, 3],
            robot[i, 4], tau)
        if v_safe != v_cmd or w_safe != w_cmd:
            stats[i, _SAFETY_ACTIVE] += 1.0
        v_cmd, w_cmd = v_safe, w_safe
    return v_cmd, w_cmd, dist, e_th


@njit(cache=True, nogil=True)
def _record(history: NDArray[np.float64], row: int, i: int, state: NDArray[np.float64],
            v_cmd: float, w_cmd: float, v: float, w: float, dist: float, e_th: float,
            wr: float, wl: float, sat: bool) -> None:
    """One row of robot ``i``'s history, in the order of :data:`COLUMNS`."""
    history[row, i, 0] = state[i, 0]
    history[row, i, 1] = state[i, 1]
    history[row, i, 2] = state[i, 2]
    history[row, i, 3] = v_cmd
    history[row, i, 4] = w_cmd
    history[row, i, 5] = v
    history[row, i, 6] = w
    history[row, i, 7] = dist
    history[row, i, 8] = e_th
    history[row, i, 9] = wr
    history[row, i, 10] = wl
    history[row, i, 11] = 1.0 if sat else 0.0


@njit(cache=True, nogil=True)
def _accumulate(s: NDArray[np.float64], k: int, v: float, w_cmd: float, dist: float,
                e_th: float, sat: bool, omega_max: float, settle_step: int, bound_D: float,
                bound_e: float, was_violating: bool) -> bool:
    """Robot's stats ``s`` (:data:`STATS`) after step k; whether |omega_cmd| > w_max now."""
    s[_MAX_ABS_V] = max(s[_MAX_ABS_V], abs(v))
    s[_MAX_ABS_OMEGA_CMD] = max(s[_MAX_ABS_OMEGA_CMD], abs(w_cmd))
    violation = abs(w_cmd) > omega_max
    if violation:
        s[_VIOLATION_STEPS] += 1.0
        if not was_violating:
            s[_VIOLATION_EPISODES] += 1.0
        if s[_FIRST_VIOLATION] < 0.0:
            s[_FIRST_VIOLATION] = k
    if sat:
        s[_SATURATION_STEPS] += 1.0
    if k >= settle_step:
        s[_MAX_D_AFTER_SETTLE] = max(s[_MAX_D_AFTER_SETTLE], dist)
    if dist > bound_D:
        s[_LAST_D_ABOVE] = k
    if abs(e_th) > bound_e:
        s[_LAST_E_THETA_ABOVE] = k
    s[_FINAL_D] = dist
    s[_FINAL_E_THETA] = e_th
    return violation


@njit(cache=True, nogil=True)
def _rearm(s: NDArray[np.float64], k: int, tau: float, dist: float, e_th: float,
           bound_D: float, delta_theta: float, v_traj_sup: float, v_max: float,
           eta_v: float) -> None:
    """The re-armed promise of robot stats ``s`` after step k: outside (5) at t_k (or at
    t_0), it is armed again at T_D_rearmed = t_k + T(D(t_k)) and what broke it before is
    forgotten; from T_D_rearmed on, a D above b_D breaks it
    (:mod:`formation_control.core.reference.settle`)."""
    if k == 0 or outside_assumption_1(e_th, delta_theta):
        if k > 0 or outside_assumption_1(e_th, delta_theta):
            s[_LAST_OUTSIDE_5] = k
        s[_T_D_REARMED] = k * tau + settle_time_from(dist, v_max, v_traj_sup, eta_v,
                                                     delta_theta, bound_D)
        s[_LAST_D_ABOVE_REARMED] = -1.0
        s[_MAX_D_REARMED] = 0.0
    if k >= s[_T_D_REARMED] / tau - 1e-9:
        s[_MAX_D_REARMED] = max(s[_MAX_D_REARMED], dist)
        if dist > bound_D:
            s[_LAST_D_ABOVE_REARMED] = k


@njit(cache=True, nogil=True)
def _arm_heading(s: NDArray[np.float64], k: int, tau: float, dist: float, e_th: float,
                 bound_e: float, u_mu: float) -> None:
    """A robot that starts on its goal (D(0) = 0: (4) has no direction, e_theta(0) is not
    defined) has its e_theta promise armed at the first step its goal is off it: from then on
    T_e_theta of (28) from the e_theta it meets, counted in steps."""
    if s[_E_THETA_ARMED] < 0.0 and dist >= SINGULAR_DISTANCE:
        excess = 0.5 * (e_th * e_th - bound_e * bound_e)
        settle = 0.0 if excess <= 0.0 else (excess / u_mu if u_mu > 0.0 else math.inf)
        s[_E_THETA_ARMED] = k + math.ceil(settle / tau - 1e-9) if settle < 1e15 else 1e18


@njit(cache=True, nogil=True)
def _closest(s: NDArray[np.float64], i: int, last: int, lead: int,
             leader_of: NDArray[np.int64], state: NDArray[np.float64]) -> None:
    """``min_separation``: robot ``i``'s closest centre distance [m] so far to the followers of
    its leader after it in the layout."""
    for j in range(i + 1, last):
        if leader_of[j] == lead:
            dx = state[i, 0] - state[j, 0]
            dy = state[i, 1] - state[j, 1]
            if dx * dx + dy * dy < s[_MIN_SEPARATION] * s[_MIN_SEPARATION]:
                s[_MIN_SEPARATION] = math.hypot(dx, dy)


@njit(cache=True, nogil=True)
def _kernel(first: int, last: int, state: NDArray[np.float64], memory: NDArray[np.float64],
            leader_of: NDArray[np.int64], slot_r: NDArray[np.float64],
            slot_a: NDArray[np.float64], ref_row: NDArray[np.int64],
            ref_x: NDArray[np.float64], ref_y: NDArray[np.float64],
            robot: NDArray[np.float64], tau: float, steps: int, stride: int,
            settle_step: NDArray[np.int64], bound_D: NDArray[np.float64],
            bound_e: NDArray[np.float64], history: NDArray[np.float64],
            stats: NDArray[np.float64], prev_violation: NDArray[np.bool_], k_begin: int,
            k_end: int, safety: NDArray[np.float64], track_separation: bool,
            promise: NDArray[np.float64]) -> None:
    """Run steps k_begin <= k < k_end of 0..steps for robots first <= i < last (a set that
    contains its leaders); record every ``stride`` steps (0: never).

    At each k every robot's command is computed from the poses at t_k, then (for k < steps) all
    poses advance to t_{k+1}. robot[i] = (R, L, max_wheel_speed, v_max, omega_max, eta_v,
    eta_omega, Omega_max). leader_of[i] = -1 for a leader tracking ref_x/ref_y[ref_row[i]], else
    the index of its leader; robot[i, 8] the bound on |theta_d_hat| (inf: the paper's law),
    promise[i] the :data:`PROMISE_COLUMNS`. ``state``, ``memory``, ``stats``,
    ``prev_violation`` carry over between calls. A follower with ``safety[i, 0]`` on filters
    its command through the barrier towards the other followers of its leader (poses at t_k,
    as the lockstep nodes do). With
    ``track_separation`` a follower's stat ``min_separation`` [m] keeps its closest centre
    distance at any t_k to the followers of its leader after it in the layout.
    """
    applied = np.zeros((last - first, 2))
    neighbours = np.zeros((last - first, 4))
    for k in range(k_begin, k_end):
        for i in range(first, last):
            v_cmd, w_cmd, dist, e_th = _command(k, i, first, last, state, memory, leader_of,
                                                slot_r, slot_a, ref_row, ref_x, ref_y, robot,
                                                tau, safety, neighbours, stats)
            v, w, wr, wl, sat = clamp_wheels(v_cmd, w_cmd, robot[i, 0], robot[i, 1], robot[i, 2])
            applied[i - first, 0] = v
            applied[i - first, 1] = w
            if stride > 0 and k % stride == 0:
                _record(history, k // stride, i, state, v_cmd, w_cmd, v, w, dist, e_th, wr, wl,
                        sat)
            prev_violation[i] = _accumulate(stats[i], k, v, w_cmd, dist, e_th, sat,
                                            robot[i, 4], settle_step[i], bound_D[i],
                                            bound_e[i], prev_violation[i])
            _rearm(stats[i], k, tau, dist, e_th, bound_D[i], promise[i, 0], promise[i, 1],
                   robot[i, 3], robot[i, 5])
            _arm_heading(stats[i], k, tau, dist, e_th, bound_e[i], promise[i, 2])
            if track_separation and leader_of[i] >= 0:
                _closest(stats[i], i, last, leader_of[i], leader_of, state)
        if k == steps:
            break
        for i in range(first, last):
            x, y, th = unicycle_step(state[i, 0], state[i, 1], state[i, 2],
                                     applied[i - first, 0], applied[i - first, 1], tau)
            state[i, 0] = x
            state[i, 1] = y
            state[i, 2] = th


@njit(cache=True, nogil=True, parallel=True)
def _kernel_spans(spans: NDArray[np.int64], state: NDArray[np.float64],
                  memory: NDArray[np.float64], leader_of: NDArray[np.int64],
                  slot_r: NDArray[np.float64], slot_a: NDArray[np.float64],
                  ref_row: NDArray[np.int64], ref_x: NDArray[np.float64],
                  ref_y: NDArray[np.float64], robot: NDArray[np.float64], tau: float,
                  steps: int, stride: int, settle_step: NDArray[np.int64],
                  bound_D: NDArray[np.float64], bound_e: NDArray[np.float64],
                  history: NDArray[np.float64], stats: NDArray[np.float64],
                  prev_violation: NDArray[np.bool_], k_begin: int, k_end: int,
                  safety: NDArray[np.float64], track_separation: bool,
                  promise: NDArray[np.float64]) -> None:
    """:func:`_kernel` for independent scenarios (rows of ``spans``) on every core: each
    scenario writes only its own robots' rows, so they run in parallel unchanged."""
    for j in prange(spans.shape[0]):
        _kernel(spans[j, 0], spans[j, 1], state, memory, leader_of, slot_r, slot_a, ref_row,
                ref_x, ref_y, robot, tau, steps, stride, settle_step, bound_D, bound_e,
                history, stats, prev_violation, k_begin, k_end, safety, track_separation,
                promise)


@dataclass
class SimResult:
    """History and per-robot statistics of one scenario.

    ``history`` has shape (rows, robots, len(COLUMNS)); ``t`` [s] the row times; ``names`` the
    robots ('leader' first, then the followers); ``stats`` one dict per robot (see ``summary``).
    """

    names: Tuple[str, ...]
    t: NDArray[np.float64]
    history: NDArray[np.float64]
    stats: NDArray[np.float64]
    tau: float
    omega_max: float
    v_max: float
    bound_D: NDArray[np.float64]
    bound_e: NDArray[np.float64]
    settle_time: NDArray[np.float64]
    #: 2 r [m] (``safety.robot_radius``): the centre distance below which two robots touch
    contact_distance: float = math.nan
    #: the followers' commands went through the collision-avoidance filter
    safety_enabled: bool = False
    #: ``stats`` over the commands that were applied, t_0 .. t_{K-1} (the command at
    #: t_K = duration is computed but never acts): shape (robots, len(STATS))
    applied_stats: Optional[NDArray[np.float64]] = None
    #: K: the last step simulated (t_K = duration)
    steps: int = 0
    #: theta_d_hat was clipped to Omega_max (``controller.theta_d_rate_limit`` on)
    clipped: bool = False

    def rearmed(self, robot: int) -> Tuple[float, str]:
        """Robot ``robot``'s re-armed promise: (T_D_rearmed [s], 'yes' | 'no' | '') where
        'yes' is D <= b_D at every t_k >= T_D_rearmed, 'no' a D above it, '' not decided
        (T_D_rearmed past the duration; see :mod:`formation_control.core.reference.settle`)."""
        s = self.stats_of(robot)
        settle = s['T_D_rearmed']
        if not settle / self.tau <= self.steps + 1e-9:
            return settle, ''
        return settle, 'no' if s['last_step_D_above_after_rearmed'] >= 0 else 'yes'

    def column(self, name: str) -> NDArray[np.float64]:
        """History of one column, shape (rows, robots)."""
        return self.history[:, :, COLUMNS.index(name)]

    def stats_of(self, robot: int) -> Dict[str, float]:
        """Robot ``robot``'s statistics by name (:data:`STATS`)."""
        return {name: float(value) for name, value in zip(STATS, self.stats[robot])}

    def summary(self) -> Dict[str, Dict[str, Any]]:
        """Per-robot summary (JSON-ready): limits, maxima, violations, bounds, settle times."""
        out: Dict[str, Dict[str, Any]] = {}
        for i, name in enumerate(self.names):
            s = self.stats_of(i)
            step = s['first_omega_violation_step']
            first = None if step < 0 else round(step * self.tau, 9)
            settle = float(self.settle_time[i])
            steps = int(s['omega_violation_steps'])
            limits = LimitSummary(self.omega_max, s['max_abs_omega_cmd'], steps,
                                  self._violations(i) if steps else [],
                                  int(s['saturation_steps']),
                                  episode_count=int(s['omega_violation_episodes']))
            after = s['max_D_after_settle']
            out[name] = {
                'v_max': self.v_max,
                'max_abs_v': s['max_abs_v'],
                **limits.to_dict(first_violation_time=first),
                'b_D': float(self.bound_D[i]),
                'b_e_theta': float(self.bound_e[i]),
                'T_D': settle if math.isfinite(settle) else None,
                'max_D_after_T_D': after if after > 0 or settle == 0.0 else None,
                'time_within_b_D': round((s['last_step_D_above_bound'] + 1.0) * self.tau, 9),
                'time_within_b_e_theta': round((s['last_step_e_theta_above_bound'] + 1.0)
                                               * self.tau, 9),
                'final_D': s['final_D'],
                'final_e_theta': s['final_e_theta'],
                **self._rearmed_summary(i),
            }
            if self.safety_enabled and i > 0:
                out[name]['safety_active_steps'] = int(s['safety_active_steps'])
        return out

    def _rearmed_summary(self, i: int) -> Dict[str, Any]:
        """The re-armed promise's entries of :meth:`summary` (robot ``i``)."""
        s = self.stats_of(i)
        settle, held = self.rearmed(i)
        last_out = s['last_step_outside_5']
        return {'last_outside_5': round(last_out * self.tau, 9) if last_out >= 0 else None,
                'T_D_rearmed': round(settle, 9) if math.isfinite(settle) else None,
                'D_rearmed_held': held or None}

    def _violations(self, i: int) -> Optional[List[Episode]]:
        """Robot ``i``'s episodes of |omega_cmd| > w_max from the history (None unless every
        step was recorded: ``record_every`` = 1)."""
        if self.t.size < 2 or abs(self.t[1] - self.t[0] - self.tau) > 1e-9 * self.tau:
            return None
        omega = np.abs(self.history[:-1, i, COLUMNS.index('omega_cmd')])
        return episodes_of(np.round(self.t[:-1], 9), omega > self.omega_max, omega,
                           self.history[:-1, i, 0], self.history[:-1, i, 1])

    def applied_count(self, stat: str) -> int:
        """A count of :data:`STATS` (``omega_violation_steps``, ``saturation_steps``) summed over
        the robots, leader included, over the applied commands t_0 .. t_{K-1}."""
        stats = self.stats if self.applied_stats is None else self.applied_stats
        return int(round(float(stats[:, STATS.index(stat)].sum())))

    @property
    def min_separation(self) -> float:
        """Closest centre distance [m] of any two followers at any t_k, from the kernel's own
        count (``simulate_batch(track_separation=True)``); nan with fewer than two followers or
        when it was not tracked."""
        if len(self.names) < 3:
            return math.nan
        return float(np.min(self.stats[1:, STATS.index('min_separation')]))

    def separation(self) -> SeparationReport:
        """Closest approach of every pair of followers over the recorded rows (every step with
        ``record_every`` = 1), against the contact distance 2 r."""
        x, y = self.column('x')[:, 1:], self.column('y')[:, 1:]
        return separation_report(self.t, x, y, self.names[1:], self.contact_distance)


@dataclass(frozen=True)
class KernelLayout:
    """Kernel inputs of a set of scenarios laid end to end."""

    state: NDArray[np.float64]
    leader_of: NDArray[np.int64]
    slot_r: NDArray[np.float64]
    slot_a: NDArray[np.float64]
    ref_row: NDArray[np.int64]
    ref_x: NDArray[np.float64]
    ref_y: NDArray[np.float64]
    robot: NDArray[np.float64]
    settle_step: NDArray[np.int64]
    bound_D: NDArray[np.float64]
    bound_e: NDArray[np.float64]
    settle_time: NDArray[np.float64]
    safety: NDArray[np.float64]
    spans: Tuple[Tuple[int, int], ...]
    #: per scenario, its rows in the order of its robots (leader, then followers): a scenario
    #: split into parts has a copy of its leader in each part, the first one is its leader
    rows_of: Tuple[Tuple[int, ...], ...] = ()
    #: per robot, :data:`PROMISE_COLUMNS` (delta_theta -inf without bounds: never re-armed)
    promise: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 3)))
    #: per robot, the step its e_theta promise is armed at (-1: at its first step off its goal)
    e_armed: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))


def leader_initial_pose(scenario: Scenario) -> Tuple[float, float, float]:
    """The leader's start pose: ``leader.initial_pose`` (a config read fills it in), else
    [x_d(0), y_d(0), DEFAULT_LEADER_HEADING]."""
    if scenario.leader_initial_pose is not None:
        return scenario.leader_initial_pose
    x0, y0 = make_trajectory(scenario.trajectory).position(0.0)
    return float(x0), float(y0), DEFAULT_LEADER_HEADING


def reference_samples(scenario: Scenario,
                      steps: int) -> Tuple[NDArray[np.float64], NDArray[np.float64]]:
    """x_d(t_k), y_d(t_k) for k = 0..steps, t_k = k tau [m] (read-only: up to
    :data:`KEPT_REFERENCE_STEPS` steps they are kept for the next scenario of the same
    reference, as a sweep has thousands)."""
    tau = scenario.controller.sample_time
    sample = _sampled_reference if steps > KEPT_REFERENCE_STEPS else _kept_reference
    return sample(scenario.trajectory, tau, steps)


#: Longest reference (in steps, 16 MB) :func:`reference_samples` keeps.
KEPT_REFERENCE_STEPS = 1_000_000


def _sampled_reference(params: TrajectoryParams, tau: float,
                       steps: int) -> Tuple[NDArray[np.float64], NDArray[np.float64]]:
    t = np.arange(steps + 1, dtype=float) * tau
    xd, yd = make_trajectory(params).position(t)
    x, y = np.asarray(xd, dtype=float), np.asarray(yd, dtype=float)
    x.setflags(write=False)
    y.setflags(write=False)
    return x, y


_kept_reference = lru_cache(maxsize=4)(_sampled_reference)


#: A scenario with at least this many followers per core is split into one part per core
#: (followers are independent given the leader: each part runs its own copy of the leader, the
#: same floating-point operations, so the results are the same bit for bit).
SPLIT_FOLLOWERS_PER_PART = 32


def split_parts(followers: int, cores: int) -> List[Tuple[int, int]]:
    """Follower index ranges [a, b) of the parts one scenario runs as."""
    count = max(1, min(cores, followers // SPLIT_FOLLOWERS_PER_PART))
    edges = [round(followers * k / count) for k in range(count + 1)]
    return [(edges[k], edges[k + 1]) for k in range(count)]


def kernel_layout(scenarios: Sequence[Scenario], steps: int, with_bounds: bool,
                  cores: int = 1,
                  reports: Optional[Sequence[FeasibilityReport]] = None) -> KernelLayout:
    """The kernel inputs of ``scenarios`` laid end to end; a scenario of many followers is
    split into :func:`split_parts` for ``cores`` cores (not with collision avoidance on: its
    followers see each other). The bounds come from ``reports`` (one per scenario) when given,
    else from :func:`check_scenario`."""
    rows: Dict[str, List[Any]] = {k: [] for k in ('state', 'leader_of', 'slot_r', 'slot_a',
                                                  'ref_row', 'robot', 'settle_step', 'bound_D',
                                                  'bound_e', 'settle_time', 'safety',
                                                  'promise', 'e_armed')}
    ref_x, ref_y = [], []
    spans: List[Tuple[int, int]] = []
    rows_of: List[Tuple[int, ...]] = []
    tau = scenarios[0].controller.sample_time
    for row, sc in enumerate(scenarios):
        xd, yd = reference_samples(sc, steps)
        ref_x.append(xd)
        ref_y.append(yd)
        r, c = sc.robot, sc.controller
        constants = [r.wheel_radius, r.wheel_base, r.max_wheel_speed, r.v_max, r.omega_max,
                     c.eta_v, c.eta_omega, c.omega_margin,
                     theta_d_rate_bound(c.clips_theta_d_hat(), c.omega_margin)]
        poses = [leader_initial_pose(sc)]
        slots = [(0.0, 0.0)]
        if sc.formation is not None:
            poses += list(sc.formation.initial_poses)
            slots += [(s.radius, s.angle) for s in sc.formation.slots]
        bounds: Optional[List[Any]] = None
        if with_bounds:
            report = check_scenario(sc) if reports is None else reports[row]
            bounds = [report.bounds[name] for name in ('leader',) + sc.follower_names]
        order: List[int] = []
        barrier = sc.barrier
        safety = [1.0 if barrier.enabled else 0.0, barrier.robot_radius, barrier.lookahead,
                  barrier.gamma, barrier.sensing_range]
        # followers with the barrier see each other: one part
        parts = split_parts(len(poses) - 1, 1 if barrier.enabled else cores)
        for part, (a, b) in enumerate(parts):
            first = len(rows['state'])
            members = [0] + list(range(1 + a, 1 + b))
            order += members if part == 0 else members[1:]
            added = _add_rows(rows, members, poses, slots, first, row, constants, bounds, tau,
                              steps, sc.feasibility.delta_theta)
            rows['safety'] += [safety] * added
            spans.append((first, first + added))
        rows_of.append(tuple(_positions(order, spans, len(parts))))
    integer = ('leader_of', 'ref_row', 'settle_step')
    arrays = {key: np.array(rows[key], dtype=np.int64 if key in integer else float)
              for key in rows if key not in ('safety', 'promise')}
    return KernelLayout(arrays['state'], arrays['leader_of'], arrays['slot_r'],
                        arrays['slot_a'], arrays['ref_row'], np.array(ref_x),
                        np.array(ref_y), arrays['robot'], arrays['settle_step'],
                        arrays['bound_D'], arrays['bound_e'], arrays['settle_time'],
                        np.array(rows['safety'], dtype=float).reshape(-1, len(SAFETY_COLUMNS)),
                        tuple(spans), tuple(rows_of),
                        np.array(rows['promise'], dtype=float).reshape(-1, len(PROMISE_COLUMNS)),
                        arrays['e_armed'])


def _positions(order: List[int], spans: List[Tuple[int, int]], parts: int) -> List[int]:
    """The rows (in the layout) of a scenario's robots in its own order, from the last
    ``parts`` spans: the first span's leader, then every part's followers."""
    out = [spans[-parts][0]]
    for a, b in spans[-parts:]:
        out += list(range(a + 1, b))
    assert len(out) == len(order)
    return out


def _add_rows(rows: Dict[str, List[Any]], members: List[int], poses: List[Any],
              slots: List[Tuple[float, float]], first: int, row: int, constants: List[float],
              bounds: Optional[List[Any]], tau: float, steps: int, delta_theta: float) -> int:
    """Append the rows of robots ``members`` (0: the leader) of one part; returns how many."""
    for i in members:
        pose, slot = poses[i], slots[i]
        rows['state'].append(list(pose))
        rows['leader_of'].append(-1 if i == 0 else first)
        rows['slot_r'].append(slot[0])
        rows['slot_a'].append(slot[1])
        rows['ref_row'].append(row)
        rows['robot'].append(constants)
        if bounds is not None:
            b = bounds[i]
            settle = b.T_D
            rows['bound_D'].append(b.b_D)
            rows['bound_e'].append(b.b_e_theta)
            rows['promise'].append([delta_theta, b.v_traj_sup, b.U_mu_e_theta])
            # armed from the start, or (-1) at the first step off the goal
            rows['e_armed'].append(float(settle_step(b.T_e_theta, tau, steps))
                                   if b.D0 > 0.0 else -1.0)
        else:
            settle = math.inf
            rows['bound_D'].append(math.inf)
            rows['bound_e'].append(math.inf)
            rows['promise'].append([-math.inf, 0.0, 0.0])
            rows['e_armed'].append(float(steps + 1))
        rows['settle_time'].append(settle)
        rows['settle_step'].append(settle_step(settle, tau, steps))
    return len(members)


def settle_step(settle_time: float, tau: float, steps: int) -> int:
    """The first step k (t_k = k tau) at or after ``settle_time`` [s], or steps + 1 when it
    lies past the horizon (or is infinite): from this step on a bound must hold."""
    if math.isfinite(settle_time) and settle_time / tau < steps + 1:
        return int(math.ceil(settle_time / tau - 1e-9))
    return steps + 1


def _steps(scenarios: Sequence[Scenario], duration: Optional[float]) -> Tuple[float, int]:
    tau = scenarios[0].controller.sample_time
    for sc in scenarios:
        if sc.controller.sample_time != tau:
            raise ValueError('a batch must share controller.sample_time')
    horizon = scenarios[0].duration if duration is None else duration
    if not horizon > 0:
        raise ValueError(f'duration = {horizon!r}: must be > 0')
    if not horizon / tau <= MAX_STEPS:
        raise ParameterError('duration', horizon, f'more than {MAX_STEPS:.0e} sample periods '
                             f'of {tau:g} s')
    if horizon < tau:
        raise ParameterError('duration', horizon, f'shorter than one sample time ({tau:g} s)')
    return tau, int(round(horizon / tau))


Progress = Callable[[int, int], None]


def available_memory() -> int:
    """Memory this process may still allocate [bytes]: the machine's free memory
    (MemAvailable), or less when the process's own address-space limit (RLIMIT_AS) leaves
    less."""
    free = _free_memory()
    try:
        import resource
        limit = resource.getrlimit(resource.RLIMIT_AS)[0]
    except (ImportError, OSError, ValueError):
        return free
    if limit == resource.RLIM_INFINITY:
        return free
    try:
        with open('/proc/self/statm') as statm:
            used = int(statm.read().split()[0]) * os.sysconf('SC_PAGE_SIZE')
    except (OSError, ValueError, IndexError):
        used = 0
    return max(0, min(free, int(limit) - used))


def _free_memory() -> int:
    """Memory this machine has free for a new allocation [bytes] (MemAvailable)."""
    try:
        with open('/proc/meminfo') as info:
            for line in info:
                if line.startswith('MemAvailable:'):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return int(os.sysconf('SC_AVPHYS_PAGES') * os.sysconf('SC_PAGE_SIZE'))


def check_memory(needed: int, duration: float) -> None:
    """Refuse a simulation of ``duration`` [s] that needs more than 80 % of the free memory
    (``needed`` [bytes]), with the figure."""
    free = available_memory()
    if needed > 0.8 * free:
        raise ParameterError('duration', duration, f'the offline simulation would need '
                             f'{needed / 2**30:.3g} GiB, and this process has '
                             f'{free / 2**30:.3g} GiB left: shorten the duration or '
                             'raise the sample time')


def simulate_batch(scenarios: Sequence[Scenario], duration: Optional[float] = None,
                   record_every: int = 1, with_bounds: bool = True,
                   progress: Optional[Progress] = None, track_separation: bool = False,
                   cores: Optional[int] = None,
                   reports: Optional[Sequence[FeasibilityReport]] = None,
                   parallel: bool = True) -> List[SimResult]:
    """Simulate several scenarios in one kernel (they share tau and the horizon [s]).

    ``record_every`` = n keeps every n-th step in the history (0 keeps none: statistics only).
    ``progress(done, total)`` is called between chunks of steps when given.
    ``track_separation`` keeps the followers' closest approach in the statistics
    (:attr:`SimResult.min_separation`, no history needed; a scenario then runs in one part).
    ``cores`` is how many parts a scenario of many followers may be split into (default:
    numba's thread count); the results are the same either way. ``reports`` (one
    :func:`check_scenario` per scenario, when the caller has them) spare checking again.
    ``parallel`` = False runs the whole batch on the calling thread (safe to call from several
    threads at once, as a Dask worker does: numba's parallel kernels are not).
    """
    tau, steps = _steps(scenarios, duration)
    count_all = sum(1 + len(sc.follower_names) for sc in scenarios)
    rows = steps // record_every + 1 if record_every > 0 else 0
    check_memory(8 * ((steps + 1) * 2 * len(scenarios) + rows * count_all * _NCOL), steps * tau)
    parts = 1 if track_separation else (numba.get_num_threads() if cores is None else cores)
    lay = kernel_layout(scenarios, steps, with_bounds, parts, reports)
    count = lay.state.shape[0]
    history = np.zeros((rows, count, _NCOL))
    stats = np.zeros((count, _NSTAT))
    # 'never' for the first violation and the last steps above the bounds
    stats[:, [_FIRST_VIOLATION, _LAST_D_ABOVE, _LAST_E_THETA_ABOVE, _LAST_OUTSIDE_5,
              _LAST_D_ABOVE_REARMED]] = -1.0
    stats[:, _MIN_SEPARATION] = math.inf if track_separation else math.nan
    stats[:, _E_THETA_ARMED] = lay.e_armed
    memory = np.full(count, math.nan)
    state = lay.state.copy()
    prev_violation = np.zeros(count, dtype=np.bool_)
    spans = np.array(lay.spans, dtype=np.int64).reshape(-1, 2)
    chunk = steps + 1 if progress is None else max(1, 200_000 // max(count, 1))
    # the last step (t_K: its command is never applied) runs on its own, so that the counts
    # over the applied commands can be read before it
    edges = sorted(set(range(0, steps + 1, chunk)) | {steps, steps + 1})
    applied = stats.copy()
    for k_begin, k_end in zip(edges[:-1], edges[1:]):
        args = (state, memory, lay.leader_of, lay.slot_r, lay.slot_a, lay.ref_row, lay.ref_x,
                lay.ref_y, lay.robot, tau, steps, record_every, lay.settle_step, lay.bound_D,
                lay.bound_e, history, stats, prev_violation, k_begin, k_end, lay.safety,
                track_separation, lay.promise)
        if parallel and len(lay.spans) > 1:
            _kernel_spans(spans, *args)
        else:                          # one scenario after the other, on this thread
            for first, last in lay.spans:
                _kernel(first, last, *args)
        if k_end == steps:
            applied = stats.copy()
        if progress is not None:
            progress(k_end, steps + 1)
    t = np.arange(rows, dtype=float) * tau * max(record_every, 1)
    results = []
    for sc, rows_of in zip(scenarios, lay.rows_of):
        a, b = rows_of[0], rows_of[-1] + 1
        # one part: its rows are contiguous (a view); a split scenario: its leader and the
        # followers of every part, gathered (the leader copies of the other parts left out)
        pick: Any = slice(a, b) if list(rows_of) == list(range(a, b)) else np.array(rows_of)
        results.append(SimResult(('leader',) + sc.follower_names, t, history[:, pick],
                                 stats[pick], tau, sc.robot.omega_max, sc.robot.v_max,
                                 lay.bound_D[pick], lay.bound_e[pick], lay.settle_time[pick],
                                 sc.barrier.separation, sc.barrier.enabled, applied[pick],
                                 steps, sc.controller.clips_theta_d_hat()))
    return results


def simulate(scenario: Scenario, duration: Optional[float] = None,
             record_every: int = 1, with_bounds: bool = True,
             progress: Optional[Progress] = None) -> SimResult:
    """Simulate one scenario for ``duration`` [s] (default ``scenario.duration``)."""
    return simulate_batch([scenario], duration, record_every, with_bounds, progress)[0]


def simulate_reference(scenario: Scenario,
                       duration: Optional[float] = None) -> NDArray[np.float64]:
    """The same maths in a plain per-robot Python loop; returns the history array only."""
    tau, steps = _steps([scenario], duration)
    xd, yd = reference_samples(scenario, steps)
    poses = [list(leader_initial_pose(scenario))]
    slots = [(0.0, 0.0)]
    if scenario.formation is not None:
        poses += [list(p) for p in scenario.formation.initial_poses]
        slots += [(s.radius, s.angle) for s in scenario.formation.slots]
    r, c, barrier = scenario.robot, scenario.controller, scenario.barrier
    memory = [math.nan] * len(poses)
    history = np.zeros((steps + 1, len(poses), _NCOL))
    for k in range(steps + 1):
        applied = []
        for i, pose in enumerate(poses):
            if i == 0:
                gx, gy = float(xd[k]), float(yd[k])
            else:
                lead = poses[0]
                gx, gy = slot_goal(lead[0], lead[1], lead[2], slots[i][0], slots[i][1])
            v_cmd, w_cmd, dist, e_th, th_d, _ = tracking_command(
                gx, gy, pose[0], pose[1], pose[2], memory[i], r.v_max, r.omega_max, c.eta_v,
                c.eta_omega, c.omega_margin, tau,
                theta_d_rate_bound(c.clips_theta_d_hat(), c.omega_margin))
            memory[i] = th_d
            if i > 0 and barrier.enabled:
                others = np.array([[p[0], p[1], wire_heading(p[2]), 0.0]
                                   for j, p in enumerate(poses) if j not in (0, i)],
                                  dtype=float).reshape(-1, 4)
                v_cmd, w_cmd, _, _ = safety_filter(
                    v_cmd, w_cmd, pose[0], pose[1], wire_heading(pose[2]), others,
                    others.shape[0],
                    barrier.robot_radius, barrier.lookahead, barrier.gamma,
                    barrier.sensing_range, r.v_max, r.omega_max, tau)
            v, w, wr, wl, sat = clamp_wheels(v_cmd, w_cmd, r.wheel_radius, r.wheel_base,
                                             r.max_wheel_speed)
            history[k, i] = (pose[0], pose[1], pose[2], v_cmd, w_cmd, v, w, dist, e_th, wr, wl,
                             float(sat))
            applied.append((v, w))
        if k == steps:
            break
        for pose, (v, w) in zip(poses, applied):
            pose[0], pose[1], pose[2] = unicycle_step(pose[0], pose[1], pose[2], v, w, tau)
    return history
