"""The collision-avoidance section of a scenario (beyond the paper): the barrier's parameters
as a frozen, validated dataclass, their defaults from the robot, and the least sensing range
that keeps the barrier sound.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Protocol

from formation_control.core.config.errors import ParameterError
from formation_control.core.config.errors import require_positive


class RobotLimits(Protocol):
    """What the safety defaults read of a robot (:class:`~formation_control.core.config.
    scenario.RobotParams`): the track width L [m], v_max [m/s] and w_max [rad/s]."""

    @property
    def wheel_base(self) -> float: ...

    @property
    def v_max(self) -> float: ...

    @property
    def omega_max(self) -> float: ...


#: Defaults of the collision-avoidance filter, relative to the robot (a key not given).
DEFAULT_RADIUS_PER_WHEEL_BASE = 0.75     # safety.robot_radius = 0.75 L [m]


DEFAULT_LOOKAHEAD_PER_RADIUS = 0.25      # safety.lookahead = 0.25 robot_radius [m]


DEFAULT_GAMMA = 5.0                      # safety.gamma [1/s]


DEFAULT_RANGE_PER_SAFE_DISTANCE = 5.0    # safety.sensing_range = 5 x 2 (r + l) [m]


@dataclass(frozen=True)
class SafetyParams:
    """The collision-avoidance filter (``safety.*``), beyond the paper.

    Attributes
    ----------
    enabled : bool
        Filter every follower's command through the barrier of
        :mod:`formation_control.core.control.safety`.
    robot_radius : float
        r [m]: the disc that bounds one robot; robot centres are kept >= 2 r apart.
    lookahead : float
        l [m]: the barrier acts on the point l ahead of the wheel axle, which moves in any
        direction (a unicycle's centre cannot move sideways).
    gamma : float
        [1/s]: the gap to the safe distance may shrink by at most gamma tau of itself per step
        (the discrete-time barrier condition); gamma tau <= 1.
    sensing_range : float
        [m]: neighbours whose look-ahead points are farther apart than this are ignored; at
        least the safe distance 2 (r + l) plus what two robots can close in one step.
    """

    enabled: bool
    robot_radius: float
    lookahead: float
    gamma: float
    sensing_range: float

    @property
    def safe_distance(self) -> float:
        """2 (r + l) [m]: the look-ahead points' separation the barrier keeps."""
        return 2.0 * (self.robot_radius + self.lookahead)

    @property
    def separation(self) -> float:
        """2 r [m]: the centre-to-centre separation below which two robots touch."""
        return 2.0 * self.robot_radius


def lookahead_speed(v_max: float, omega_max: float, lookahead: float) -> float:
    """The fastest a look-ahead point ``lookahead`` [m] ahead of the axle moves inside the box
    |v| <= v_max [m/s], |omega| <= omega_max [rad/s] of (3) [m/s]."""
    return math.hypot(v_max, lookahead * omega_max)


def min_sensing_range(robot_radius: float, lookahead: float, v_max: float, omega_max: float,
                      tau: float) -> float:
    """Smallest sensing range [m] that keeps the guarantee: 2 (r + l) plus the distance two
    look-ahead points close in one step, 2 tau sqrt(v_max^2 + (l omega_max)^2)."""
    return (2.0 * (robot_radius + lookahead)
            + 2.0 * tau * lookahead_speed(v_max, omega_max, lookahead))


def safety_params(robot: RobotLimits, tau: float, enabled: bool = False,
                  robot_radius: Optional[float] = None, lookahead: Optional[float] = None,
                  gamma: Optional[float] = None,
                  sensing_range: Optional[float] = None) -> SafetyParams:
    """:class:`SafetyParams` with the defaults filled in and the cross-key rules checked:
    gamma tau <= 1, sensing_range >= :func:`min_sensing_range`."""
    radius = (DEFAULT_RADIUS_PER_WHEEL_BASE * robot.wheel_base if robot_radius is None
              else robot_radius)
    require_positive('safety.robot_radius', radius)
    ahead = DEFAULT_LOOKAHEAD_PER_RADIUS * radius if lookahead is None else lookahead
    require_positive('safety.lookahead', ahead)
    rate = DEFAULT_GAMMA if gamma is None else gamma
    require_positive('safety.gamma', rate)
    if rate * tau > 1.0:
        raise ParameterError('safety.gamma', rate, f'must be <= 1 / controller.sample_time = '
                             f'{1.0 / tau:.6g} 1/s (the gap may shrink by at most itself in '
                             'one step)')
    least = min_sensing_range(radius, ahead, robot.v_max, robot.omega_max, tau)
    reach = DEFAULT_RANGE_PER_SAFE_DISTANCE * 2.0 * (radius + ahead)
    reach = max(reach, least) if sensing_range is None else sensing_range
    require_positive('safety.sensing_range', reach)
    if reach < least * (1.0 - 1e-12):
        raise ParameterError('safety.sensing_range', reach, f'must be >= {least:.6g} m: the '
                             'safe distance 2 (safety.robot_radius + safety.lookahead) plus what '
                             'two robots close in one sample time')
    return SafetyParams(bool(enabled), float(radius), float(ahead), float(rate), float(reach))
