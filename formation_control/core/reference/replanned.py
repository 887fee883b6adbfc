"""A goal reference replanned while it runs (the virtual leader's live goals): the plans one
after the other, each from the time it was made. Pure: numpy only."""
from __future__ import annotations

import math
from typing import List, Tuple

import numpy as np

from formation_control.core.reference.goals import GoalPath
from formation_control.core.reference.path import Time, Trajectory, Vec


class Replanned(Trajectory):
    """A goal reference replanned while it runs: ``first`` from t = 0, each later plan from the
    time [s] it was made, as its own t = 0 (its start is where the one before was then:
    position, heading, speed and curvature continue)."""

    def __init__(self, first: GoalPath) -> None:
        self.pieces: List[Tuple[float, GoalPath]] = [(0.0, first)]
        self.period = first.period

    @property
    def current(self) -> GoalPath:
        """The plan in force (the newest)."""
        return self.pieces[-1][1]

    def replace_from(self, t: float, plan: GoalPath) -> None:
        """``plan`` from ``t`` [s] on."""
        self.pieces.append((t, plan))
        self.period = t + plan.period

    def _piece(self, t: float) -> Tuple[float, GoalPath]:
        for start, plan in reversed(self.pieces):
            if t >= start:
                return start, plan
        return self.pieces[0]

    def _map(self, t: Time, what: str) -> Vec:
        if np.ndim(t) == 0:
            start, plan = self._piece(float(t))
            out: Vec = getattr(plan, what)(float(t) - start)
            return out
        tt = np.asarray(t, dtype=float)
        x, y = np.empty(tt.shape), np.empty(tt.shape)
        bounds = [p[0] for p in self.pieces[1:]] + [math.inf]
        for (start, plan), end in zip(self.pieces, bounds):
            mask = (tt >= start) & (tt < end) if start > 0 else tt < end
            if mask.any():
                px, py = getattr(plan, what)(tt[mask] - start)
                x[mask], y[mask] = px, py
        return x, y

    def position(self, t: Time) -> Vec:
        return self._map(t, 'position')

    def velocity(self, t: Time) -> Vec:
        return self._map(t, 'velocity')

    def acceleration(self, t: Time) -> Vec:
        return self._map(t, 'acceleration')

    def state_at(self, t: float) -> Tuple[float, float, float, float, float]:
        """(x, y [m], heading [rad], speed [m/s], curvature [1/m]) at ``t`` [s]."""
        start, plan = self._piece(t)
        return plan.state_at(t - start)
