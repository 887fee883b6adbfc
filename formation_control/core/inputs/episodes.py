"""Episodes of a condition over a stream of samples (|omega_cmd| > w_max, a saturated wheel):
one tracker for the live checker and the bag analyser, one episode type in their summaries."""
from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any, Dict, List, Optional

import numpy as np
from numpy.typing import ArrayLike


@dataclass
class Episode:
    """One stretch of consecutive samples where the condition held.

    ``start`` [s] and ``start_step`` of its first sample, where the robot was then (``x``,
    ``y`` [m]), the ``peak`` value over it, ``end`` [s]: the first sample without the condition
    (None while it lasts), ``steps``: how many samples it held for.
    """

    start: float
    start_step: int
    x: float
    y: float
    peak: float
    end: Optional[float] = None
    steps: int = 1

    def to_dict(self) -> Dict[str, Any]:
        """JSON-ready."""
        return asdict(self)


@dataclass
class EpisodeTracker:
    """The episodes of one condition, one sample at a time."""

    episodes: List[Episode] = field(default_factory=list)
    active: bool = False

    def sample(self, holds: bool, t: float, step: int, value: float, x: float,
               y: float) -> Optional[str]:
        """A sample at ``t`` [s], step ``step``, of ``value`` with the robot at (x, y) [m].
        Returns 'start' when it starts an episode, 'end' when it ends one, else None."""
        if holds and not self.active:
            self.episodes.append(Episode(t, step, x, y, value))
            self.active = True
            return 'start'
        if holds:
            current = self.episodes[-1]
            current.steps += 1
            current.peak = max(current.peak, value)
            return None
        if self.active:
            self.episodes[-1].end = t
            self.active = False
            return 'end'
        return None


def episodes_of(t: ArrayLike, holds: ArrayLike, value: ArrayLike, x: ArrayLike, y: ArrayLike,
                first_step: int = 0) -> List[Episode]:
    """The episodes of a whole recorded series at once (what :class:`EpisodeTracker` gives
    sample by sample): sample k at ``t[k]`` [s], step ``first_step + k``, robot at (x, y)."""
    flags = np.asarray(holds, dtype=bool)
    t, value, x, y = (np.asarray(a, dtype=float) for a in (t, value, x, y))
    # the samples of every episode and the first one after each (its end)
    inside = flags | np.concatenate(([False], flags[:-1]))
    tracker = EpisodeTracker()
    for k in np.flatnonzero(inside):
        tracker.sample(bool(flags[k]), float(t[k]), first_step + int(k), float(value[k]),
                       float(x[k]), float(y[k]))
    return tracker.episodes


@dataclass
class LimitSummary:
    """What every summary says of one robot against the input limits (3) and the wheel limit
    (1): the checker's (live), the analyser's (a bag) and the simulator's (offline).

    ``omega_max`` [rad/s], ``max_abs_omega_cmd`` [rad/s] over the run, the steps with
    |omega_cmd| > w_max and their episodes (``violations``; None where the episodes were not
    kept, then ``episode_count`` says how many), the steps with a wheel at its limit.
    """

    omega_max: Optional[float]
    max_abs_omega_cmd: float
    omega_violation_steps: int
    violations: Optional[List[Episode]]
    wheel_saturation_steps: int
    episode_count: Optional[int] = None

    @property
    def omega_violation_episodes(self) -> int:
        """How many episodes of |omega_cmd| > w_max."""
        if self.violations is not None:
            return len(self.violations)
        return self.episode_count or 0

    def to_dict(self, first_violation_time: Optional[float] = None) -> Dict[str, Any]:
        """JSON-ready, the keys every summary shares."""
        first = (self.violations[0].start if self.violations else first_violation_time)
        return {'omega_max': self.omega_max, 'max_abs_omega_cmd': self.max_abs_omega_cmd,
                'omega_violation_steps': self.omega_violation_steps,
                'omega_violation_episodes': self.omega_violation_episodes,
                'first_omega_violation_time': first,
                'violations': (None if self.violations is None
                               else [e.to_dict() for e in self.violations]),
                'wheel_saturation_steps': self.wheel_saturation_steps}
