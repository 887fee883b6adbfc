"""Episodes of a condition over a stream of samples (|omega_cmd| > w_max, a saturated wheel):
one tracker for the live checker and the bag analyser, one episode type in their summaries."""
from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any, Dict, List, Optional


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
