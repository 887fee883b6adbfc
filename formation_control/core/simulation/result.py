"""The result object of a simulation (:class:`SimResult`): the recorded history, the per-robot
statistics by name, the re-armed promise and the separation of the followers; no plotting.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Dict, List, Optional, Tuple

import numpy as np
from numpy.typing import NDArray

from formation_control.core.inputs.episodes import Episode, episodes_of, LimitSummary
from formation_control.core.control.separation import SeparationReport, separation_report

from formation_control.core.simulation.kernel import COLUMNS, STATS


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
