"""Differential-drive kinematics: wheel map (1), wheel-speed clamp, exact step of (34).

Scalar functions on floats (``math`` only) so the ROS nodes call them directly and the offline
simulator compiles the very same code into its kernel.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import List, Tuple

from formation_control.core._jit import jitable
from formation_control.core.floating import hypot, remainder

#: |omega| below which the exact step of (34) is taken as a straight line [rad/s].
STRAIGHT_LINE_OMEGA = 1e-9


@jitable
def body_velocity(wheel_right: float, wheel_left: float, wheel_radius: float,
                  wheel_base: float) -> Tuple[float, float]:
    """(v [m/s], omega [rad/s]) from wheel speeds [rad/s], eq. (1)."""
    v = wheel_radius * (wheel_right + wheel_left) / 2.0
    omega = wheel_radius * (wheel_right - wheel_left) / wheel_base
    return v, omega


@jitable
def wheel_speeds(v: float, omega: float, wheel_radius: float,
                 wheel_base: float) -> Tuple[float, float]:
    """(omega_r, omega_l) [rad/s] realising (v [m/s], omega [rad/s]): the inverse of (1)."""
    wheel_right = (v + omega * wheel_base / 2.0) / wheel_radius
    wheel_left = (v - omega * wheel_base / 2.0) / wheel_radius
    return wheel_right, wheel_left


@jitable
def clip_wheel_speed(speed: float, max_wheel_speed: float) -> float:
    """A wheel speed [rad/s] clipped to [-max_wheel_speed, max_wheel_speed]: the motors' limit."""
    return min(max(speed, -max_wheel_speed), max_wheel_speed)


@jitable
def clamp_wheels(v: float, omega: float, wheel_radius: float, wheel_base: float,
                 max_wheel_speed: float) -> Tuple[float, float, float, float, bool]:
    """Apply the motors' limit (step 4 of the discrete-time contract).

    Each wheel speed of (1) is clipped to [-max_wheel_speed, max_wheel_speed] [rad/s] and the
    clipped pair mapped back with (1).

    Returns
    -------
    (v_applied [m/s], omega_applied [rad/s], wheel_right_cmd, wheel_left_cmd [rad/s], saturated)
        ``wheel_*_cmd`` are the speeds the command asked for, before clipping.
    """
    wheel_right, wheel_left = wheel_speeds(v, omega, wheel_radius, wheel_base)
    right = clip_wheel_speed(wheel_right, max_wheel_speed)
    left = clip_wheel_speed(wheel_left, max_wheel_speed)
    saturated = right != wheel_right or left != wheel_left
    if not saturated:
        return v, omega, wheel_right, wheel_left, False
    v_applied, omega_applied = body_velocity(right, left, wheel_radius, wheel_base)
    return v_applied, omega_applied, wheel_right, wheel_left, True


@jitable
def unicycle_step(x: float, y: float, theta: float, v: float, omega: float,
                  dt: float) -> Tuple[float, float, float]:
    """Exact solution of (34) over ``dt`` [s] with (v, omega) held constant.

    An arc of radius v/omega; a straight line when |omega| < 1e-9 rad/s. The heading is not
    wrapped: it is the continuous angle the controller compares theta_d with.
    """
    theta_next = theta + omega * dt
    if abs(omega) < STRAIGHT_LINE_OMEGA:
        return x + v * math.cos(theta) * dt, y + v * math.sin(theta) * dt, theta_next
    ratio = v / omega
    return (x + ratio * (math.sin(theta_next) - math.sin(theta)),
            y - ratio * (math.cos(theta_next) - math.cos(theta)),
            theta_next)


@jitable
def implausible_motion(previous: Tuple[float, float, float], current: Tuple[float, float, float],
                       dt: float, v_max: float, omega_max: float,
                       slack_distance: float = 0.05, slack_angle: float = 0.1) -> bool:
    """True when a robot cannot have moved from ``previous`` to ``current`` (x [m], y [m],
    theta [rad]) in ``dt`` [s] within its limits v_max [m/s], omega_max [rad/s] (twice the
    limits plus a slack): a restarted simulator or a relocalised pose. The tracking estimator
    (7) must restart then, or theta_d_hat spikes by the jump over tau. The turn is the wrapped
    heading difference: a heading that crosses +-pi (a yaw from a quaternion) has not jumped.
    """
    dt = max(dt, 0.0)
    distance = hypot(current[0] - previous[0], current[1] - previous[1])
    turn = abs(remainder(current[2] - previous[2], 2.0 * math.pi))
    return (distance > 2.0 * v_max * dt + slack_distance
            or turn > 2.0 * omega_max * dt + slack_angle)


@jitable
def drive_step(x: float, y: float, theta: float, angle_right: float, angle_left: float,
               v_cmd: float, omega_cmd: float, dt: float, wheel_radius: float,
               wheel_base: float, max_wheel_speed: float
               ) -> Tuple[float, float, float, float, float, float, float, float, float, float,
                          float]:
    """One step of a differential-drive robot: hold (v_cmd [m/s], omega_cmd [rad/s]) for
    ``dt`` [s], the wheel speeds it asks for clipped to ``max_wheel_speed`` [rad/s] (1), the
    wheel angles [rad] turned by the applied speeds, then the exact step (34) from the pose
    (x, y [m], theta [rad]).

    Returns
    -------
    (x, y, theta, v, omega [applied], wheel_right_cmd, wheel_left_cmd, wheel_right,
     wheel_left [applied, rad/s], angle_right, angle_left [rad])
    """
    v, omega, right_cmd, left_cmd, _ = clamp_wheels(v_cmd, omega_cmd, wheel_radius,
                                                    wheel_base, max_wheel_speed)
    right = clip_wheel_speed(right_cmd, max_wheel_speed)
    left = clip_wheel_speed(left_cmd, max_wheel_speed)
    x, y, theta = unicycle_step(x, y, theta, v, omega, dt)
    return (x, y, theta, v, omega, right_cmd, left_cmd, right, left, angle_right + right * dt,
            angle_left + left * dt)


@dataclass
class DiffDriveState:
    """A differential-drive robot moved by (34) under the wheel clamp (1), one step at a time
    (what ``robot_sim`` holds).

    The pose (``x``, ``y`` [m], ``theta`` [rad], continuous), the body speeds applied over the
    last step (``v`` [m/s], ``omega`` [rad/s]), the wheel speeds commanded before the clamp and
    applied after it (right, left) [rad/s], and the wheel angles (right, left) [rad].
    """

    x: float
    y: float
    theta: float
    v: float = 0.0
    omega: float = 0.0
    wheels_cmd: Tuple[float, float] = (0.0, 0.0)
    wheels_applied: Tuple[float, float] = (0.0, 0.0)
    wheel_angle: List[float] = field(default_factory=lambda: [0.0, 0.0])

    def step(self, v_cmd: float, omega_cmd: float, dt: float, wheel_radius: float,
             wheel_base: float, max_wheel_speed: float) -> None:
        """Hold the command (v_cmd [m/s], omega_cmd [rad/s]) for ``dt`` [s]: the wheel speeds
        it asks for, clipped to ``max_wheel_speed`` [rad/s] (1), then the exact step (34)
        (:func:`drive_step`)."""
        (self.x, self.y, self.theta, self.v, self.omega, right_cmd, left_cmd, right, left,
         self.wheel_angle[0], self.wheel_angle[1]) = drive_step(
            self.x, self.y, self.theta, self.wheel_angle[0], self.wheel_angle[1], v_cmd,
            omega_cmd, dt, wheel_radius, wheel_base, max_wheel_speed)
        self.wheels_cmd, self.wheels_applied = (right_cmd, left_cmd), (right, left)
