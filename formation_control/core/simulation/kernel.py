"""The compiled step of the offline simulator: one numba kernel over every robot of a batch of
scenarios, with the exact discrete step of the lockstep contract (each robot's command from the
poses at t_k, then all advance with the exact step of (34)), the per-robot statistics it
accumulates and the columns of the history it records. The scalar functions it inlines are the
ones the ROS nodes call.
"""
from __future__ import annotations

import math
from typing import Tuple

import numpy as np
from numpy.typing import NDArray

from formation_control.core._jit import drop_stale_cache, register_jitables
from formation_control.core.control.controller import SINGULAR_DISTANCE, tracking_command
from formation_control.core.control.slots import slot_goal
from formation_control.core.control.kinematics import clamp_wheels, unicycle_step
from formation_control.core.control.safety import safety_filter, wire_heading
from formation_control.core.reference.settle import outside_assumption_1, settle_time_from

from numba import njit, prange


#: The modules whose functions the kernels inline (their change must recompile the kernels).
KERNEL_SOURCES = ('simulation/kernel.py', 'control/controller.py', 'control/kinematics.py',
                  'control/slots.py', 'control/safety.py', 'control/leader_predictor.py',
                  'inputs/stamps.py', 'inputs/received.py', 'inputs/frames.py',
                  'reference/settle.py', 'floating.py', '_jit.py')
drop_stale_cache(__file__, 'kernel.', KERNEL_SOURCES)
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
