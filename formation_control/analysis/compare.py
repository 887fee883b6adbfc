"""Two runs of the same scenario side by side: the formation error D of a run against a baseline.

Used for faults (a lossy network, a restart) against the same formation without them: after
settling, ``|D_run(t) - D_baseline(t)|`` must stay within ``factor * b_D`` (b_D of the ultimate
bound (20) for that robot). Both runs are aligned on their own leader t = 0 (realtime runs
start at different wall times); the run's D is interpolated at the baseline's sample times.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Dict, Optional

import numpy as np

from formation_control.analysis.metrics import Analysis, entry_time
from formation_control.core.config.json_ready import json_ready


@dataclass
class RobotComparison:
    """One robot: D difference after ``settle_time`` [s], against ``limit`` = factor * b_D [m]."""

    name: str
    b_D: float
    settle_time: float
    limit: float
    samples: int
    max_abs_D_difference: float
    mean_abs_D_difference: float
    max_D: float              # the run's largest D after settling [m]
    max_D_baseline: float     # the baseline's [m]
    within: bool
    judged: bool = True       # False: the runs are too short after settling (see ``reason``)
    reason: str = ''


@dataclass
class Comparison:
    """Every follower of the run against the baseline (see :func:`compare_runs`)."""

    baseline: str
    factor: float
    robots: Dict[str, RobotComparison]

    @property
    def judged(self) -> Dict[str, RobotComparison]:
        """The robots with samples after settling in both runs."""
        return {n: r for n, r in self.robots.items() if r.judged}

    @property
    def within(self) -> bool:
        """True when every judged robot stayed within its limit and at least one was judged
        (a run too short to judge any robot does not pass)."""
        judged = self.judged
        return bool(judged) and all(r.within for r in judged.values())

    def to_dict(self) -> Dict[str, Any]:
        """JSON-ready (goes to summary.json under ``comparison``)."""
        ready: Dict[str, Any] = json_ready(
            {'baseline': self.baseline, 'factor': self.factor, 'within': self.within,
             'robots': {n: asdict(r) for n, r in self.robots.items()}})
        return ready


def settle_time(analysis: Analysis, name: str) -> Optional[float]:
    """When the offline simulation's D of ``name`` enters b_D for good [s from t = 0]."""
    offline = analysis.offline
    if offline is None or name not in offline.names:
        return None
    i = offline.names.index(name)
    return entry_time(offline.t, offline.history[:, i, 7], float(offline.bound_D[i]))


def compare_runs(run: Analysis, baseline: Analysis, factor: float = 2.0,
                 settle: Optional[float] = None) -> Comparison:
    """D of every follower of ``run`` against ``baseline`` after settling.

    ``settle`` [s from t = 0] defaults per robot to :func:`settle_time` of the baseline (the
    offline simulation's entry into b_D). A robot with no samples after settling in either run
    counts as not within its limit. Both analyses need the scenario (D, b_D).
    """
    if factor <= 0 or not math.isfinite(factor):
        raise ValueError(f'factor = {factor}: must be finite and > 0')
    robots: Dict[str, RobotComparison] = {}
    for name, m in run.robots.items():
        base = baseline.robots.get(name)
        if name == 'leader' or base is None or m.b_D is None:
            continue
        t_settle = settle if settle is not None else settle_time(baseline, name)
        if t_settle is None:
            t_settle = math.inf
        tb = base.D_t - baseline.t0
        tr = m.D_t - run.t0
        limit = factor * m.b_D
        keep = np.zeros(tb.size, dtype=bool)
        if tr.size:
            keep = (tb >= t_settle) & (tb >= tr[0]) & (tb <= tr[-1])
        if not np.any(keep):
            end = min(float(tb[-1]) if tb.size else 0.0, float(tr[-1]) if tr.size else 0.0)
            if not math.isfinite(t_settle):
                why = (f'the runs end at t = {end:.1f} s and the offline simulation of that '
                       'span has not entered b_D yet: no settling time to compare from (run '
                       'longer, or give --settle)')
            else:
                why = (f'the runs end at t = {end:.1f} s, before its settling time '
                       f't = {t_settle:.1f} s (when the offline simulation enters b_D)')
            robots[name] = RobotComparison(name, m.b_D, t_settle, limit, 0, math.nan, math.nan,
                                           math.nan, math.nan, False, False,
                                           f'too short to judge: {why}')
            continue
        d_run = np.interp(tb[keep], tr, m.D)
        diff = np.abs(d_run - base.D[keep])
        robots[name] = RobotComparison(
            name=name, b_D=m.b_D, settle_time=t_settle, limit=limit, samples=int(diff.size),
            max_abs_D_difference=float(np.max(diff)),
            mean_abs_D_difference=float(np.mean(diff)), max_D=float(np.max(d_run)),
            max_D_baseline=float(np.max(base.D[keep])),
            within=bool(np.max(diff) <= limit))
    return Comparison(str(baseline.bag.path), factor, robots)
