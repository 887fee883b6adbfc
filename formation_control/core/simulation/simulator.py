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
from typing import Any, Callable, List, Optional, Sequence, Tuple

import numpy as np
from numpy.typing import NDArray

from formation_control.core.control.controller import theta_d_rate_bound, tracking_command
from formation_control.core.reference.feasibility import FeasibilityReport
from formation_control.core.control.slots import slot_goal
from formation_control.core.control.kinematics import clamp_wheels, unicycle_step
from formation_control.core.config.errors import ParameterError
from formation_control.core.config.parser import MAX_STEPS
from formation_control.core.config.scenario import Scenario
from formation_control.core.control.safety import safety_filter, wire_heading

import numba
from formation_control.core.simulation.kernel import (_E_THETA_ARMED, _FIRST_VIOLATION,
                                                      _LAST_D_ABOVE, _LAST_D_ABOVE_REARMED,
                                                      _LAST_E_THETA_ABOVE, _LAST_OUTSIDE_5,
                                                      _MIN_SEPARATION, COLUMNS, KERNEL_SOURCES,
                                                      PROMISE_COLUMNS, SAFETY_COLUMNS, STATS,
                                                      _NCOL, _NSTAT, _kernel, _kernel_spans)
from formation_control.core.simulation.layout import (KEPT_REFERENCE_STEPS, KernelLayout,
                                                      SPLIT_FOLLOWERS_PER_PART, kernel_layout,
                                                      leader_initial_pose, reference_samples,
                                                      settle_step, split_parts)
from formation_control.core.simulation.memory import available_memory, check_memory
from formation_control.core.simulation.result import SimResult

#: What the simulation package offers (kernel, layout, result and memory hold the parts).
__all__ = ['COLUMNS', 'KEPT_REFERENCE_STEPS', 'KERNEL_SOURCES', 'KernelLayout', 'PROMISE_COLUMNS',
           'SAFETY_COLUMNS', 'SPLIT_FOLLOWERS_PER_PART', 'STATS', 'SimResult', 'available_memory',
           'check_memory', 'kernel_layout', 'leader_initial_pose', 'reference_samples',
           'settle_step', 'simulate', 'simulate_batch', 'simulate_reference', 'split_parts']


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
