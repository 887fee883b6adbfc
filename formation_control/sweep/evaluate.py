"""One sweep scenario from its sample to its row: the config's parameters with the sampled
values, the one validator (:func:`scenario_from_parameters`), the feasibility check of
:func:`check_scenario` and the compiled simulator, statistics only.

:func:`evaluate_samples` is what a worker runs, in this process, a process pool or on a Dask
cluster: it draws its samples from the seed itself, so a task is a range of indices and the rows
do not depend on where, or batched with which others, a sample ran. A task runs on the thread
that calls it (one core; thread-safe, as a Dask worker's threads need).
"""
from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from formation_control.core.config.parser import scenario_from_parameters
from formation_control.core.config.errors import ParameterError
from formation_control.core.reference.feasibility import FeasibilityReport, check_scenario
from formation_control.core.control.slots import slot_goal
from formation_control.core.config.scenario import Scenario
from formation_control.core.simulation.simulator import (STATS, SimResult, leader_initial_pose,
                                                         settle_step, simulate_batch)
from formation_control.sweep.space import Sample, VaryRange, draw_sample, start_offset

#: The paper's conditions, in the order of the verdict columns (``cond_9`` ...).
CONDITIONS = ('(9)', '(13)', '(14)', '(38)', '(39)')
PASS, FAIL, INVALID = 'PASS', 'FAIL', 'INVALID'

#: Reference samples one simulator batch may hold [bytes]: a batch of long, finely sampled
#: scenarios is cut smaller rather than refused.
BATCH_REFERENCE_BYTES = 256 * 2**20


@dataclass(frozen=True)
class SweepSpec:
    """What every scenario of a sweep shares: the config's flat parameters (``-p`` overrides
    applied), the varied ranges, the seed, the horizon [s] (None: the config's), the radius [m]
    of the random start around each slot (None: the config's starts) and the follower count."""

    base: Mapping[str, Any]
    ranges: Tuple[VaryRange, ...]
    seed: int
    duration: Optional[float]
    pose_radius: Optional[float]
    followers: int

    def sample(self, index: int) -> Sample:
        """Sample ``index`` (the same wherever it is drawn)."""
        return draw_sample(self.ranges, self.seed, index, self.followers,
                           self.pose_radius is not None)


@dataclass(frozen=True)
class Verdicts:
    """PASS / FAIL of each condition of :data:`CONDITIONS` ('' where it does not apply), of
    the per-slot check, and overall (INVALID when the sample was refused). ``cond_5`` is
    Assumption 1 (5) at t = 0 for every robot (cos e_theta(0) >= delta_theta): not part of
    the overall verdict, it says whether the theorem covers the start."""

    conditions: Tuple[str, ...]
    slot_check: str
    overall: str
    cond_5: str = ''


@dataclass(frozen=True)
class Measured:
    """What the simulation of one scenario measured, against the bounds of Theorem 1.

    Lengths in m, angles in rad, times in s. ``b_D``, ``b_e_theta``, ``T_D`` are the largest
    over the robots (leader included); ``max_D_final`` the largest follower D at t = duration;
    ``max_D_after_settle`` the largest D of any robot after its own T_D (nan when some robot's
    T_D is past the duration); ``D_ratio`` the largest of D after T_D over b_D of the same
    robot; ``D_bound_held`` / ``e_theta_bound_held`` 'yes', 'no' or '' (not decided within
    the duration); ``violation_steps`` the (robot, step) pairs with |omega_cmd| > w_max and
    ``clamped_steps`` those whose wheel speeds were clamped, over t = 0 .. duration - tau;
    ``min_separation`` the closest approach of two followers (nan with fewer than two).
    Where a bound was broken after its settle time, ``D_broken_until`` / ``e_theta_broken_until``
    is the last instant any robot was above it (a start transient or the whole run);
    ``first_violation_time`` the first instant some command exceeded w_max (nan: none).
    ``T_D_rearmed`` is the largest re-armed settle time over the robots (nan when some robot's
    lies past the duration) and ``D_rearmed_held`` the re-armed promise: 'yes' every robot
    kept D <= b_D from its T_D_rearmed on, 'no' some robot did not, '' not decided
    (formation_control.core.reference.settle).
    """

    b_D: float
    b_e_theta: float
    T_D: float
    max_D_final: float
    max_D_after_settle: float
    D_ratio: float
    D_bound_held: str
    e_theta_bound_held: str
    violation_steps: int
    clamped_steps: int
    min_separation: float
    robot_steps: int
    D_broken_until: float = math.nan
    e_theta_broken_until: float = math.nan
    first_violation_time: float = math.nan
    T_D_rearmed: float = math.nan
    D_rearmed_held: str = ''
    #: the largest of D after T_D_rearmed over b_D of the same robot (nan: none decided)
    D_rearmed_ratio: float = math.nan


@dataclass(frozen=True)
class SweepRow:
    """One row of ``results.csv``: the sample, its values, its verdicts and, for a valid
    sample, what was measured; ``reason`` says why an invalid one was refused."""

    sample: int
    values: Tuple[float, ...]
    verdicts: Verdicts
    measured: Optional[Measured] = None
    reason: str = ''


def sample_parameters(spec: SweepSpec, sample: Sample) -> Dict[str, Any]:
    """The flat parameters of one sample: the config's, the sampled values, the horizon."""
    params = dict(spec.base)
    for r, value in zip(spec.ranges, sample.values):
        params[r.name] = value
    if spec.duration is not None:
        params['duration'] = spec.duration
    return params


def sample_scenario(spec: SweepSpec, sample: Sample) -> Tuple[Dict[str, Any], Scenario]:
    """The flat parameters and the validated scenario of one sample; with random starts, the
    followers' ``formation.initial_poses`` drawn around their slots at t = 0 of this sample's
    formation. Raises :class:`ParameterError` for a sample the validator refuses."""
    params = sample_parameters(spec, sample)
    scenario = scenario_from_parameters(params)
    if sample.pose_draws is None or scenario.formation is None or spec.pose_radius is None:
        return params, scenario
    lx, ly, lth = leader_initial_pose(scenario)
    poses: List[float] = []
    for slot, draw in zip(scenario.formation.slots, sample.pose_draws):
        gx, gy = slot_goal(lx, ly, lth, slot.radius, slot.angle)
        dx, dy, heading = start_offset(draw, spec.pose_radius)
        poses += [gx + dx, gy + dy, heading]
    params['formation.initial_poses'] = poses
    return params, scenario_from_parameters(params)


def verdicts_of(report: FeasibilityReport) -> Verdicts:
    """The verdict columns of a feasibility report."""
    held = {c.equation: (PASS if c.holds else FAIL) for c in report.conditions}
    slots = PASS if all(s.ok for s in report.slots) else FAIL
    inside = all(b.inside_assumption_1 for b in report.bounds.values())
    return Verdicts(tuple(held.get(eq, '') for eq in CONDITIONS), slots,
                    PASS if report.ok else FAIL, PASS if inside else FAIL)


def invalid_row(sample: Sample, reason: str) -> SweepRow:
    """The row of a refused sample."""
    blank = ('',) * len(CONDITIONS)
    return SweepRow(sample.index, sample.values, Verdicts(blank, '', INVALID), None,
                    ' '.join(reason.split()))


def _held(last_above: Sequence[float], settle: Sequence[int], steps: int,
          tau: float) -> Tuple[str, float]:
    """('no', the last instant [s] a robot was above its bound after its settle step), or
    ('', nan) if some robot's settle step is past the horizon and none broke it, else
    ('yes', nan)."""
    broken = [last for last, s in zip(last_above, settle) if s <= steps and last >= s]
    if broken:
        return 'no', round(max(broken) * tau, 9)
    return ('' if any(s > steps for s in settle) else 'yes'), math.nan


def measured_of(result: SimResult, report: FeasibilityReport, names: Sequence[str],
                steps: int) -> Measured:
    """The measured columns of one simulated scenario (statistics only)."""
    tau = result.tau
    stats = result.stats
    bounds = [report.bounds[name] for name in names]
    settle_d = [settle_step(b.T_D, tau, steps) for b in bounds]
    # armed at T_e_theta, or for a robot that starts on its goal at its first step off it
    settle_e = [min(int(a), steps + 1)
                for a in stats[:, STATS.index('e_theta_armed_step')].tolist()]
    after = stats[:, STATS.index('max_D_after_settle')]
    decided = [i for i, s in enumerate(settle_d) if s <= steps]
    ratios = [float(after[i]) / bounds[i].b_D for i in decided
              if math.isfinite(bounds[i].b_D) and bounds[i].b_D > 0.0]
    final_d = stats[1:, STATS.index('final_D')]
    d_held, d_until = _held(stats[:, STATS.index('last_step_D_above_bound')].tolist(),
                            settle_d, steps, tau)
    e_held, e_until = _held(stats[:, STATS.index('last_step_e_theta_above_bound')].tolist(),
                            settle_e, steps, tau)
    violations = result.applied_count('omega_violation_steps')
    first = stats[:, STATS.index('first_omega_violation_step')]
    rearmed = [result.rearmed(i) for i in range(len(names))]
    rearmed_held = ('no' if any(h == 'no' for _, h in rearmed)
                    else '' if any(h == '' for _, h in rearmed) else 'yes')
    after_rearmed = stats[:, STATS.index('max_D_after_rearmed')]
    rearmed_ratios = [float(after_rearmed[i]) / bounds[i].b_D
                      for i, (_, held) in enumerate(rearmed)
                      if held and math.isfinite(bounds[i].b_D) and bounds[i].b_D > 0.0]
    return Measured(
        b_D=max(b.b_D for b in bounds),
        b_e_theta=max(b.b_e_theta for b in bounds),
        T_D=max(b.T_D for b in bounds),
        max_D_final=float(np.max(final_d)) if final_d.size else math.nan,
        max_D_after_settle=(float(max(after[i] for i in decided))
                            if len(decided) == len(names) else math.nan),
        D_ratio=max(ratios) if ratios else math.nan,
        D_bound_held=d_held,
        e_theta_bound_held=e_held,
        violation_steps=violations,
        clamped_steps=result.applied_count('saturation_steps'),
        min_separation=result.min_separation,
        robot_steps=len(names) * (steps + 1),
        D_broken_until=d_until, e_theta_broken_until=e_until,
        first_violation_time=(round(float(first[first >= 0].min()) * tau, 9) if violations
                              else math.nan),
        T_D_rearmed=(round(max(t for t, _ in rearmed), 9) if all(h for _, h in rearmed)
                     else math.nan),
        D_rearmed_held=rearmed_held,
        D_rearmed_ratio=max(rearmed_ratios) if rearmed_ratios else math.nan)


@dataclass(frozen=True)
class _Checked:
    sample: Sample
    scenario: Scenario
    report: FeasibilityReport


def evaluate_samples(spec: SweepSpec, first: int, stop: int) -> List[SweepRow]:
    """The rows of samples ``first`` .. ``stop - 1``, in index order."""
    rows: Dict[int, SweepRow] = {}
    groups: Dict[Tuple[float, int], List[_Checked]] = defaultdict(list)
    for index in range(first, stop):
        sample = spec.sample(index)
        try:
            _, scenario = sample_scenario(spec, sample)
            report = check_scenario(scenario)
        except (ParameterError, ValueError, ArithmeticError) as exc:
            rows[index] = invalid_row(sample, str(exc))
            continue
        tau = scenario.controller.sample_time
        groups[(tau, int(round(scenario.duration / tau)))].append(
            _Checked(sample, scenario, report))
    for (tau, steps), members in groups.items():
        size = max(1, BATCH_REFERENCE_BYTES // (16 * (steps + 1)))
        for a in range(0, len(members), size):
            for row in _simulated(spec, members[a:a + size], steps):
                rows[row.sample] = row
    return [rows[i] for i in sorted(rows)]


def _simulated(spec: SweepSpec, batch: Sequence[_Checked], steps: int) -> List[SweepRow]:
    """Simulate one batch (shared tau and horizon); a batch the simulator refuses (memory)
    becomes rows with its reason."""
    try:
        results = simulate_batch([c.scenario for c in batch], duration=batch[0].scenario.duration,
                                 record_every=0, track_separation=True, cores=1,
                                 reports=[c.report for c in batch], parallel=False)
    except ParameterError as exc:
        return [invalid_row(c.sample, str(exc)) for c in batch]
    rows = []
    for checked, result in zip(batch, results):
        names = ('leader',) + checked.scenario.follower_names
        rows.append(SweepRow(checked.sample.index, checked.sample.values,
                             verdicts_of(checked.report),
                             measured_of(result, checked.report, names, steps)))
    return rows
