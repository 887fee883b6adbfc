"""Scenario parameters as frozen, validated dataclasses (Table I, Examples 1-3).

Every field carries its unit; validation raises :class:`ParameterError` naming the dotted
parameter of the params file (``robot.max_wheel_speed``), the value and the rule.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional, Sequence, Tuple

from formation_control.core.pose import Pose
from formation_control.core.config.errors import ParameterError
from formation_control.core.config.names import check_follower_name
from formation_control.core.config.errors import (require_finite, require_open_unit,
                                                  require_positive)
from formation_control.core.config.safety_params import (DEFAULT_GAMMA,
                                                         DEFAULT_LOOKAHEAD_PER_RADIUS,
                                                         DEFAULT_RADIUS_PER_WHEEL_BASE,
                                                         DEFAULT_RANGE_PER_SAFE_DISTANCE,
                                                         SafetyParams, lookahead_speed,
                                                         min_sensing_range, safety_params)

#: The scenario's dataclasses (the safety section's from safety_params).
__all__ = ['ControllerParams', 'DEFAULT_GAMMA', 'DEFAULT_LEADER_HEADING',
           'DEFAULT_LOOKAHEAD_PER_RADIUS', 'DEFAULT_RADIUS_PER_WHEEL_BASE',
           'DEFAULT_RANGE_PER_SAFE_DISTANCE', 'EXTERNAL_DURATION', 'FeasibilityParams',
           'FormationParams', 'PlanLimits', 'RATE_LIMIT_CHOICES', 'RobotParams', 'SafetyParams',
           'Scenario', 'Slot', 'TRAJECTORY_TYPES', 'TrajectoryParams', 'lookahead_speed',
           'min_sensing_range', 'poses_from_flat', 'safety_params']

#: The leader's start heading [rad] when ``leader.initial_pose`` is not given (Examples 1-3).
DEFAULT_LEADER_HEADING = 1.57
TRAJECTORY_TYPES = ('ellipse', 'circle', 'lemniscate', 'waypoints', 'goals', 'external')

#: How long a run with an external leader lasts when the config gives no ``duration`` [s].
EXTERNAL_DURATION = 60.0


@dataclass(frozen=True)
class RobotParams:
    """Differential-drive robot (Table I).

    Attributes
    ----------
    wheel_radius : float
        R [m].
    wheel_base : float
        Track width L [m].
    max_wheel_speed : float
        omega_{r,l}^max [rad/s], the motors' limit.
    max_linear_speed, max_angular_speed : float or None
        v_max [m/s], omega_max [rad/s]; default to (3). A given value must not exceed (3).
    """

    wheel_radius: float
    wheel_base: float
    max_wheel_speed: float
    max_linear_speed: Optional[float] = None
    max_angular_speed: Optional[float] = None

    def __post_init__(self) -> None:
        require_positive('robot.wheel_radius', self.wheel_radius)
        require_positive('robot.wheel_base', self.wheel_base)
        require_positive('robot.max_wheel_speed', self.max_wheel_speed)
        for name, given, limit in (
                ('robot.max_linear_speed', self.max_linear_speed, self.wheel_limit_linear_speed),
                ('robot.max_angular_speed', self.max_angular_speed,
                 self.wheel_limit_angular_speed)):
            if given is None:
                continue
            require_positive(name, given)
            if given > limit * (1.0 + 1e-12):
                raise ParameterError(name, given,
                                     f'must not exceed the wheel limit of (3), {limit:.6g}')

    @property
    def wheel_limit_linear_speed(self) -> float:
        """R * omega_wheel_max / 2, eq. (3) [m/s]."""
        return self.wheel_radius * self.max_wheel_speed / 2.0

    @property
    def wheel_limit_angular_speed(self) -> float:
        """R * omega_wheel_max / L, eq. (3) [rad/s]."""
        return self.wheel_radius * self.max_wheel_speed / self.wheel_base

    @property
    def v_max(self) -> float:
        """v_max used by the controller (11) [m/s]: the given value, else (3)."""
        if self.max_linear_speed is None:
            return self.wheel_limit_linear_speed
        return self.max_linear_speed

    @property
    def omega_max(self) -> float:
        """omega_max used by the controller (12) and the checker [rad/s]: given, else (3)."""
        if self.max_angular_speed is None:
            return self.wheel_limit_angular_speed
        return self.max_angular_speed


#: The values of ``controller.theta_d_rate_limit`` (and of the nodes' ``theta_d_rate_limit``).
RATE_LIMIT_CHOICES = ('auto', 'on', 'off')


@dataclass(frozen=True)
class ControllerParams:
    """Gains of the controller (11), (12) (Table I).

    Attributes
    ----------
    eta_v : float
        eta_v of (11) [1/m].
    eta_omega : float
        eta_omega of (12) [1/rad].
    sample_time : float
        tau [s] of (7), in (0, 1).
    epsilon : float
        epsilon_theta [rad/s], bound on the error of the estimate (7), eq. (8).
    omega_margin : float
        Omega_max [rad/s] of (12), (14).
    theta_d_rate_limit : str
        ``on``: theta_d_hat of (7) is clipped to [-Omega_max, Omega_max] before (12), so
        |omega| <= omega_max holds by construction; ``off``: the paper's law unchanged;
        ``auto``: on in realtime, off in lockstep and offline (the paper's figures).
    """

    eta_v: float
    eta_omega: float
    sample_time: float
    epsilon: float
    omega_margin: float
    theta_d_rate_limit: str = 'auto'

    def __post_init__(self) -> None:
        require_positive('controller.eta_v', self.eta_v)
        require_positive('controller.eta_omega', self.eta_omega)
        require_open_unit('controller.sample_time', self.sample_time)
        require_positive('controller.epsilon', self.epsilon)
        require_positive('controller.omega_margin', self.omega_margin)
        if self.theta_d_rate_limit not in RATE_LIMIT_CHOICES:
            raise ParameterError('controller.theta_d_rate_limit', self.theta_d_rate_limit,
                                 f'must be one of {", ".join(RATE_LIMIT_CHOICES)}')

    def clips_theta_d_hat(self, by_default: bool = False) -> bool:
        """Whether theta_d_hat is clipped to Omega_max: ``on``, or ``auto`` where the time mode
        clips by default (``by_default``: realtime); offline ``auto`` is the paper's law."""
        return self.theta_d_rate_limit == 'on' or (self.theta_d_rate_limit == 'auto'
                                                   and by_default)

    def law(self, by_default: bool = False) -> str:
        """The law's name for reports: 'clipped theta_d_hat' or "the paper's"."""
        return ("theta_d_hat clipped to Omega_max" if self.clips_theta_d_hat(by_default)
                else "the paper's (theta_d_hat unclipped)")


@dataclass(frozen=True)
class PlanLimits:
    """What a reference planned through goals must keep (formation_control.core.reference.
    goals), from the scenario: the robot's v_max [m/s], the authority w_max - Omega_max
    [rad/s] left to the feedback term, delta_theta of (9), the formation's slots (offsets [m]
    in the leader frame) and its size R_f [m] (0: no formation)."""

    v_max: float
    rate_limit: float
    delta_theta: float
    slots: Tuple[Tuple[float, float], ...] = ()
    formation_size: float = 0.0


@dataclass(frozen=True)
class TrajectoryParams:
    """Reference trajectory x_d(t) of the virtual leader.

    ``type`` is one of ellipse (center, semi_axes, period), circle (center, radius, period),
    lemniscate (center, semi_axes, period), waypoints (closed spline through ``waypoints`` at
    constant ``speed``), goals (from ``start``, the leader's pose [m, m, rad], through
    ``goals`` in order at up to ``speed``, planned within ``plan``: see
    formation_control.core.reference.goals) or external: no x_d, the leader is a robot
    (``leader_relay``) that stays within the envelope the formation is checked for,
    ``max_speed`` [m/s] and ``min_turn_radius`` [m]. Lengths in m, period in s, speed in m/s.
    """

    type: str
    center: Tuple[float, float] = (0.0, 0.0)
    semi_axes: Tuple[float, float] = (10.0, 10.0)
    radius: float = 10.0
    period: float = 200.0
    waypoints: Tuple[Tuple[float, float], ...] = ()
    speed: float = 0.1
    max_speed: float = 0.0
    min_turn_radius: float = 0.0
    goals: Tuple[Tuple[float, float], ...] = ()
    start: Tuple[float, float, float] = (0.0, 0.0, 0.0)
    plan: Optional[PlanLimits] = None

    @property
    def external(self) -> bool:
        """True when the leader is a robot: no reference x_d, an envelope instead."""
        return self.type == 'external'

    def __post_init__(self) -> None:
        if self.type not in TRAJECTORY_TYPES:
            raise ParameterError('trajectory.type', self.type,
                                 f'must be one of {", ".join(TRAJECTORY_TYPES)}')
        if len(self.center) != 2:
            raise ParameterError('trajectory.center', self.center, 'must be [x, y]')
        for value in self.center:
            require_finite('trajectory.center', value)
        if self.type in ('ellipse', 'lemniscate'):
            if len(self.semi_axes) != 2:
                raise ParameterError('trajectory.semi_axes', self.semi_axes, 'must be [a, b]')
            for value in self.semi_axes:
                require_positive('trajectory.semi_axes', value)
        if self.type == 'circle':
            require_positive('trajectory.radius', self.radius)
        if self.type == 'waypoints':
            if len(self.waypoints) < 3:
                raise ParameterError('trajectory.waypoints', self.waypoints,
                                     'needs at least 3 points (a flat [x1, y1, x2, y2, ...] list)')
            for point in self.waypoints:
                for value in point:
                    require_finite('trajectory.waypoints', value)
            for a, b in zip(self.waypoints, self.waypoints[1:] + self.waypoints[:1]):
                if math.hypot(a[0] - b[0], a[1] - b[1]) < 1e-9:
                    raise ParameterError('trajectory.waypoints', a,
                                         'consecutive waypoints must differ')
            require_positive('trajectory.speed', self.speed)
        elif self.type == 'goals':
            for point in self.goals:
                for value in point:
                    require_finite('trajectory.goals', value)
            require_positive('trajectory.speed', self.speed)
        elif self.external:
            require_positive('trajectory.max_speed', self.max_speed)
            require_positive('trajectory.min_turn_radius', self.min_turn_radius)
        else:
            require_positive('trajectory.period', self.period)


@dataclass(frozen=True)
class Slot:
    """A formation slot in polar form about the virtual leader, eq. (35).

    Attributes
    ----------
    radius : float
        R_f (or the slot's distance from the leader) [m], >= 0.
    angle : float
        alpha_i [rad], measured from the leader's heading.
    """

    radius: float
    angle: float

    @staticmethod
    def from_offset(x: float, y: float) -> 'Slot':
        """Slot of a local offset (x forward, y left) in the leader frame [m]."""
        return Slot(math.hypot(x, y), math.atan2(y, x))

    @property
    def offset(self) -> Tuple[float, float]:
        """b_i^des of (35): (R_f cos alpha, R_f sin alpha) [m]."""
        return (self.radius * math.cos(self.angle), self.radius * math.sin(self.angle))


@dataclass(frozen=True)
class FormationParams:
    """Followers, their slots and initial poses [x m, y m, theta rad]."""

    followers: Tuple[str, ...]
    slots: Tuple[Slot, ...]
    initial_poses: Tuple[Pose, ...]
    radius: Optional[float] = None   # R_f when given as a circle (radius + angles)

    def __post_init__(self) -> None:
        if len(self.followers) == 0:
            raise ParameterError('formation.followers', list(self.followers),
                                 'needs at least one follower')
        if len(set(self.followers)) != len(self.followers):
            raise ParameterError('formation.followers', list(self.followers),
                                 'names must be unique')
        for name in self.followers:
            check_follower_name(name)
        if len(self.slots) != len(self.followers):
            raise ParameterError('formation.angles', len(self.slots),
                                 f'needs one slot per follower ({len(self.followers)})')
        if len(self.initial_poses) != len(self.followers):
            raise ParameterError('formation.initial_poses', len(self.initial_poses),
                                 f'needs one [x, y, theta] per follower ({len(self.followers)})')
        for slot in self.slots:
            require_finite('formation.angles', slot.angle)
            require_finite('formation.radius', slot.radius)
            if slot.radius < 0.0:
                raise ParameterError('formation.radius', slot.radius, 'must be >= 0')
        for pose in self.initial_poses:
            for value in pose:
                require_finite('formation.initial_poses', value)

    @property
    def size(self) -> float:
        """Formation size used for (38), (39) [m]: R_f, or the farthest slot's distance."""
        if self.radius is not None:
            return self.radius
        return max(slot.radius for slot in self.slots)


@dataclass(frozen=True)
class FeasibilityParams:
    """delta_theta of (5), (9) and zeta of (17), (23) (both dimensionless, in (0, 1))."""

    delta_theta: float = 0.99
    zeta: float = 0.01

    def __post_init__(self) -> None:
        require_open_unit('feasibility.delta_theta', self.delta_theta)
        require_open_unit('feasibility.zeta', self.zeta)


@dataclass(frozen=True)
class Scenario:
    """Everything one run needs: robots, gains, reference, leader, formation, duration [s]."""

    robot: RobotParams
    controller: ControllerParams
    trajectory: TrajectoryParams
    leader_initial_pose: Optional[Pose] = None
    formation: Optional[FormationParams] = None
    duration: float = 200.0
    feasibility: FeasibilityParams = field(default_factory=FeasibilityParams)
    #: the collision-avoidance filter; None: off, with the robot's defaults (filled in here)
    safety: Optional[SafetyParams] = None

    def __post_init__(self) -> None:
        if self.safety is None:
            object.__setattr__(self, 'safety',
                               safety_params(self.robot, self.controller.sample_time))
        require_positive('duration', self.duration)
        if self.duration < self.controller.sample_time:
            raise ParameterError('duration', self.duration,
                                 'must be at least one sample time')
        if self.leader_initial_pose is not None:
            if len(self.leader_initial_pose) != 3:
                raise ParameterError('leader.initial_pose', self.leader_initial_pose,
                                     'must be [x, y, theta]')
            for value in self.leader_initial_pose:
                require_finite('leader.initial_pose', value)

    @property
    def barrier(self) -> SafetyParams:
        """The collision-avoidance parameters (``safety``, filled in by the constructor)."""
        assert self.safety is not None
        return self.safety

    @property
    def follower_names(self) -> Tuple[str, ...]:
        """Follower names in config order (empty without a formation)."""
        return () if self.formation is None else self.formation.followers

    @property
    def steps(self) -> int:
        """Number of sample periods in ``duration``."""
        return int(round(self.duration / self.controller.sample_time))


def poses_from_flat(name: str, flat: Sequence[float]) -> Tuple[Pose, ...]:
    """[x1, y1, th1, x2, ...] -> ((x1, y1, th1), ...); the length must be a multiple of 3."""
    if len(flat) % 3 != 0:
        raise ParameterError(name, list(flat), 'must be a flat list [x, y, theta, x, ...]')
    values = [float(v) for v in flat]
    return tuple((values[i], values[i + 1], values[i + 2]) for i in range(0, len(values), 3))
