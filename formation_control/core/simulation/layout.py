"""How a batch of scenarios becomes the kernel's arrays (:class:`KernelLayout`): robots laid end
to end, a large formation split into parts over the cores, the reference sampled once per
step, and each robot's settle step, bounds and promise.
"""
from __future__ import annotations

import math
from functools import lru_cache
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np
from numpy.typing import NDArray

from formation_control.core.control.controller import theta_d_rate_bound
from formation_control.core.reference.feasibility import FeasibilityReport, check_scenario
from formation_control.core.config.scenario import (DEFAULT_LEADER_HEADING, Scenario,
                                                    TrajectoryParams)
from formation_control.core.reference.factory import make_trajectory

from formation_control.core.simulation.kernel import PROMISE_COLUMNS, SAFETY_COLUMNS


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
