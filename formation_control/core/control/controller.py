"""Tracking controller with input constraints: (4), (7), (11), (12) for one robot, (40), (41).

The discrete-time contract is the README's (Time modes). The only memory is theta_d of the
previous step (NaN when there is none); it is an explicit argument and return value, so the same
scalar function serves the ROS nodes, the offline simulator kernel and the plain-loop baseline.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple, Optional, Tuple

from formation_control.core._jit import jitable
from formation_control.core.floating import hypot

#: D [m] below which the robot is at its goal: v = omega = 0 and the memory is cleared
#: (the singular point of (4)).
SINGULAR_DISTANCE = 1e-6

TWO_PI = 2.0 * math.pi


@jitable
def wrap_to_pi(angle: float) -> float:
    """Angle [rad] mapped into (-pi, pi]."""
    return angle + TWO_PI * math.floor((math.pi - angle) / TWO_PI)


@jitable
def unwrap_against(angle: float, reference: float) -> float:
    """``angle`` plus the multiple of 2 pi that puts it within (-pi, pi] of ``reference`` [rad]."""
    return reference + wrap_to_pi(angle - reference)


@jitable
def tracking_command(goal_x: float, goal_y: float, x: float, y: float, theta: float,
                     theta_d_prev: float, v_max: float, omega_max: float, eta_v: float,
                     eta_omega: float, omega_margin: float, tau: float,
                     rate_limit: float) -> Tuple[float, float, float, float, float, float]:
    """One step of the controller (11), (12) towards ``(goal_x, goal_y)`` [m].

    Parameters
    ----------
    goal_x, goal_y : float
        x_d(t_k) (leader) or B_i^des(t_k) of (36) (follower) [m].
    x, y, theta : float
        Robot pose [m, m, rad]; theta continuous (not wrapped).
    theta_d_prev : float
        theta_d of the previous step [rad], NaN when there is none.
    v_max, omega_max : float
        Limits of (3) [m/s, rad/s].
    eta_v, eta_omega, omega_margin, tau : float
        eta_v [1/m], eta_omega [1/rad], Omega_max [rad/s], sample time [s].
    rate_limit : float
        Bound [rad/s] on |theta_d_hat| before it enters (12): ``inf`` is the paper's law
        unchanged; Omega_max (``controller.theta_d_rate_limit: on``, see
        :func:`theta_d_rate_bound`) makes |omega| <= omega_max hold by construction.

    Returns
    -------
    (v [m/s], omega [rad/s], D [m], e_theta [rad], theta_d [rad], theta_d_hat [rad/s])
        ``theta_d`` is NaN at the singular point (memory cleared); pass it back as
        ``theta_d_prev`` next step: it is the unclipped theta_d of (4), whatever
        ``rate_limit`` is. ``theta_d_hat`` is the estimate that entered (12) (clipped).
    """
    e_x = goal_x - x
    e_y = goal_y - y
    distance = hypot(e_x, e_y)
    if distance < SINGULAR_DISTANCE:                    # singular point of (4): zero controller
        return 0.0, 0.0, distance, 0.0, math.nan, 0.0
    heading = math.atan2(e_y, e_x)                       # (4) before unwrap
    if math.isnan(theta_d_prev):
        theta_d = unwrap_against(heading, theta)         # e_theta starts in (-pi, pi]
        theta_d_hat = 0.0
    else:
        theta_d = unwrap_against(heading, theta_d_prev)  # (4) unwrap
        theta_d_hat = (theta_d - theta_d_prev) / tau     # (7) backward difference
    if theta_d_hat > rate_limit:                         # the clip (inf: never)
        theta_d_hat = rate_limit
    elif theta_d_hat < -rate_limit:
        theta_d_hat = -rate_limit
    e_theta = theta_d - theta
    v = v_max * math.cos(e_theta) * eta_v * distance / (1.0 + eta_v * distance)      # (11)
    omega = (omega_max - omega_margin) * math.tanh(eta_omega * e_theta) + theta_d_hat  # (12)
    if rate_limit <= omega_margin:
        # |(w_max - Omega) tanh(.) + theta_d_hat| <= w_max holds exactly; keep it so in
        # floating point too (3.6 + 7.9 = 11.500000000000002)
        omega = min(max(omega, -omega_max), omega_max)
    return v, omega, distance, e_theta, theta_d, theta_d_hat


@jitable
def measured_interval(stamp: int, last_stamp: int, tau: float) -> float:
    """realtime: the dt [s] of the backward difference (7) from the stamp [ns] of the last
    command to ``stamp``: the interval that really passed, within [tau / 2, 10 tau]."""
    return min(max((stamp - last_stamp) / 1e9, 0.5 * tau), 10.0 * tau)


@jitable
def theta_d_rate_bound(clipped: bool, omega_margin: float) -> float:
    """The ``rate_limit`` of :func:`tracking_command` [rad/s]: Omega_max when theta_d_hat is
    clipped (``controller.theta_d_rate_limit`` on), else inf (the paper's law)."""
    return omega_margin if clipped else math.inf


class Command(NamedTuple):
    """Output of one controller step (units as in :func:`tracking_command`)."""

    v: float
    omega: float
    distance: float
    e_theta: float
    theta_d: float
    theta_d_hat: float


@dataclass
class TrackingController:
    """Stateful wrapper for one robot (the ROS nodes use this); the maths is
    :func:`tracking_command`.

    Attributes are v_max [m/s], omega_max [rad/s], eta_v [1/m], eta_omega [1/rad],
    omega_margin (Omega_max) [rad/s] and tau [s]; ``theta_d_prev`` is the memory of (7).
    """

    v_max: float
    omega_max: float
    eta_v: float
    eta_omega: float
    omega_margin: float
    tau: float
    theta_d_prev: float = math.nan
    #: |theta_d_hat| is kept within this [rad/s] before (12) (inf: the paper's controller
    #: unchanged; Omega_max: |omega| <= omega_max by construction, see
    #: :func:`tracking_command`).
    rate_limit: float = math.inf

    def command(self, goal_x: float, goal_y: float, x: float, y: float,
                theta: float, dt: Optional[float] = None) -> Command:
        """Controller output for this step; updates the theta_d memory.

        ``dt`` [s] is the time since the previous step for the backward difference (7)
        (default: tau, the discrete-time contract; realtime passes the measured interval).
        """
        step = self.tau if dt is None else dt
        result = Command(*tracking_command(goal_x, goal_y, x, y, theta, self.theta_d_prev,
                                           self.v_max, self.omega_max, self.eta_v,
                                           self.eta_omega, self.omega_margin, step,
                                           self.rate_limit))
        self.theta_d_prev = result.theta_d
        return result

    def reset(self) -> None:
        """Forget theta_d: the next step restarts the estimator (7) with theta_d_hat = 0."""
        self.theta_d_prev = math.nan
