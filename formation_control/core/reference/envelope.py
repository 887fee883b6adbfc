"""The envelope of a leader that is a robot (``trajectory.type: external``): the fastest it goes,
``max_speed`` v_L [m/s], and its tightest turn, ``min_turn_radius`` rho_L [m]. There is no x_d to
sample; the formation is checked for every motion within the envelope, and the live leader is
watched against it.

What the checks take of the envelope (the paper's quantities on a reference of speed <= v_L and
radius of curvature >= rho_L):

- |v_traj^sup| = v_L and R_des^min = rho_L in (9), (38), (39);
- a slot b = (b_x, b_y) in the leader frame, on a steady turn of radius rho at speed v, moves at
  v sqrt((1 -+ b_y / rho)^2 + (b_x / rho)^2) (the sign that of the turn), largest at rho = rho_L
  turning away from the slot: v_L sqrt((1 + |b_y| / rho_L)^2 + (b_x / rho_L)^2), which is the
  speed the per-slot check and the slot's ultimate bound use;
- the direction of every slot point turns at the leader's heading rate, at most v_L / rho_L.

Steady turns only: the envelope does not bound how fast the leader changes its curvature, and a
leader that does so abruptly makes the slot points' direction rate spike beyond v_L / rho_L.
"""
from __future__ import annotations

import math
from typing import List, Optional, Tuple

from formation_control.core.config.scenario import Slot

NAN = math.nan


def slot_speed(max_speed: float, min_turn_radius: float, slot: Slot) -> float:
    """The fastest the point of ``slot`` moves [m/s] while the leader stays in the envelope."""
    bx, by = slot.offset
    return max_speed * math.hypot(1.0 + abs(by) / min_turn_radius, bx / min_turn_radius)


def heading_rate(max_speed: float, min_turn_radius: float) -> float:
    """The fastest the leader (and each slot point's direction) turns [rad/s]: v_L / rho_L."""
    return max_speed / min_turn_radius


class EnvelopeWatch:
    """The live leader against its envelope, one pose at a time: its speed [m/s] and radius of
    curvature [m] over the last ``window`` [s] of poses (a difference over a window, not over
    one step: a localised pose is noisy), and the episodes outside it.

    ``tolerance`` (a fraction) keeps a leader exactly at its limit from flickering in and out.
    """

    def __init__(self, max_speed: float, min_turn_radius: float, window: float = 0.5,
                 tolerance: float = 0.02) -> None:
        self.max_speed = max_speed
        self.min_turn_radius = min_turn_radius
        self.window = window
        self.tolerance = tolerance
        self.poses: List[Tuple[float, float, float, float]] = []   # t [s], x, y, heading
        self.outside = False
        self.episodes: List[dict[str, float]] = []
        self.max_seen_speed = 0.0
        self.min_seen_radius = math.inf

    def offer(self, t: float, x: float, y: float, yaw: float) -> Optional[str]:
        """The leader at ``t`` [s], (x, y) [m], heading ``yaw`` [rad]. Returns the line that
        starts or ends an episode outside the envelope, else None."""
        if self.poses and t <= self.poses[-1][0]:
            return None
        if self.poses:
            yaw = self.poses[-1][3] + math.remainder(yaw - self.poses[-1][3], 2.0 * math.pi)
        self.poses.append((t, x, y, yaw))
        while self.poses[0][0] < t - self.window and len(self.poses) > 2:
            self.poses.pop(0)
        t0, x0, y0, yaw0 = self.poses[0]
        span = t - t0
        if span < 0.5 * self.window:
            return None
        speed = math.hypot(x - x0, y - y0) / span
        turn = abs(yaw - yaw0) / span
        radius = speed / turn if turn > 0.0 else math.inf
        self.max_seen_speed = max(self.max_seen_speed, speed)
        if speed > 0.1 * self.max_speed:          # a leader at rest turns on the spot freely
            self.min_seen_radius = min(self.min_seen_radius, radius)
        fast = speed > self.max_speed * (1.0 + self.tolerance)
        tight = speed > 0.1 * self.max_speed and radius < self.min_turn_radius * (
            1.0 - self.tolerance)
        return self._episode(t, x, y, fast or tight, speed, radius)

    def _episode(self, t: float, x: float, y: float, outside: bool, speed: float,
                 radius: float) -> Optional[str]:
        if outside and not self.outside:
            self.outside = True
            self.episodes.append({'start': t, 'end': NAN, 'x': x, 'y': y, 'max_speed': speed,
                                  'min_radius': radius})
            what = (f'speed {speed:.3f} m/s > {self.max_speed:g} m/s'
                    if speed > self.max_speed * (1.0 + self.tolerance) else
                    f'turn radius {radius:.3f} m < {self.min_turn_radius:g} m')
            return (f'leader outside its envelope at t = {t:.2f} s, ({x:.2f}, {y:.2f}): {what}; '
                    "the formation's guarantees do not hold there")
        if outside:
            episode = self.episodes[-1]
            episode['max_speed'] = max(episode['max_speed'], speed)
            episode['min_radius'] = min(episode['min_radius'], radius)
            return None
        if self.outside:
            self.outside = False
            episode = self.episodes[-1]
            episode['end'] = t
            return (f'leader back within its envelope at t = {t:.2f} s (outside for '
                    f'{t - episode["start"]:.2f} s: {self.extremes(episode)})')
        return None

    def extremes(self, episode: dict[str, float]) -> str:
        """What an episode went beyond: its top speed, its tightest turn, or both."""
        parts = []
        if episode['max_speed'] > self.max_speed * (1.0 + self.tolerance):
            parts.append(f'up to {episode["max_speed"]:.3f} m/s')
        if episode['min_radius'] < self.min_turn_radius * (1.0 - self.tolerance):
            parts.append(f'turns down to {episode["min_radius"]:.3f} m')
        return ', '.join(parts) or 'at its limits'

    def summary(self) -> dict[str, object]:
        """JSON-ready: the envelope, what the leader did, the episodes outside it."""
        return {'max_speed': self.max_speed, 'min_turn_radius': self.min_turn_radius,
                'max_seen_speed': self.max_seen_speed,
                'min_seen_radius': (None if math.isinf(self.min_seen_radius)
                                    else self.min_seen_radius),
                'episodes': [dict(e, end=None if math.isnan(e['end']) else e['end'])
                             for e in self.episodes]}
