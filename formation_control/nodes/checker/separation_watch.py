"""The followers' closest approach as the checker sees it: one log line when a pair comes
closer than 2 r (``safety.robot_radius``, centre to centre) and one when it is apart again.

Lockstep: every follower's position at a stamp, sampled once all of them are here (the same
samples on every run); realtime: each robot's state as it comes, against the others' states of
its time (SeparationMonitor.update)."""
from __future__ import annotations

from typing import Any, Callable, Dict, Optional, Tuple

from rclpy.node import Node

from formation_control.core.control.separation import SeparationMonitor
from formation_control.core.inputs.stamps import NS_PER_S

#: Positions kept per stamp while a lockstep step waits for every follower's.
POSITIONS_KEPT = 256


class SeparationWatch:
    """``monitor``'s samples from the followers' states; ``t0()`` is the leader's t = 0 [s];
    ``sampled(stamp)`` is told of each lockstep sample (stamp [ns])."""

    def __init__(self, node: Node, monitor: SeparationMonitor, followers: Tuple[str, ...],
                 by_stamp: bool, t0: Callable[[], float],
                 sampled: Callable[[int], None] = lambda stamp: None) -> None:
        self.node = node
        self.monitor = monitor
        self.followers = followers
        self.t0 = t0
        self.sampled = sampled
        self.positions_at: Dict[int, Dict[str, Tuple[float, float]]] = {}
        self._sample = self._at_stamp if by_stamp else self._as_it_comes

    def position(self, name: str, stamp: int, position: Tuple[float, float]) -> None:
        """Follower ``name`` at ``position`` [m] at ``stamp`` [ns]."""
        if len(self.followers) < 2:
            return
        t = stamp / NS_PER_S - self.t0()          # since the leader's t = 0
        sampled = self._sample(t, name, stamp, position)
        if sampled is None:
            return
        started, ended = sampled
        for a, b, d in started:
            self.node.get_logger().warning(
                f'{a} and {b} closer than 2 r = {self.monitor.contact:g} m at t = {t:.2f} '
                f's: {d:.3f} m centre to centre')
        for a, b, episode in ended:
            self.node.get_logger().info(
                f'{a} and {b} apart again after t = {episode.end:.2f} s (closest '
                f'{episode.minimum:.3f} m at t = {episode.time:.2f} s)')

    def _at_stamp(self, t: float, name: str, stamp: int,
                  position: Tuple[float, float]) -> Optional[Tuple[Any, Any]]:
        """lockstep: every follower's position at ``stamp``, once all of them are here."""
        at = self.positions_at.setdefault(stamp, {})
        at.setdefault(name, position)
        if len(at) < len(self.followers):
            while len(self.positions_at) > POSITIONS_KEPT:
                del self.positions_at[next(iter(self.positions_at))]
            return None
        del self.positions_at[stamp]
        out = self.monitor.sample(t, at)
        self.sampled(stamp)
        return out

    def _as_it_comes(self, t: float, name: str, stamp: int,
                     position: Tuple[float, float]) -> Optional[Tuple[Any, Any]]:
        """realtime: each robot's state as it comes, against the others' of its time."""
        return self.monitor.update(t, name, position[0], position[1])
