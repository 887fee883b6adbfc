"""The paper's conditions and ultimate bounds as numbers: (9), (13), (14), (38), (39) each a
:class:`Condition` (the two sides and the verdict), and the bounds b_D of (24) and b_e_theta of
(30) of one robot with the settle times they come with.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Tuple


from formation_control.core.reference.settle import outside_assumption_1


@dataclass(frozen=True)
class Condition:
    """One inequality ``lhs relation rhs`` of the paper, evaluated."""

    equation: str
    description: str
    lhs_text: str
    lhs: float
    relation: str
    rhs_text: str
    rhs: float

    @property
    def holds(self) -> bool:
        """True when the inequality holds strictly."""
        return self.lhs > self.rhs if self.relation == '>' else self.lhs < self.rhs


@dataclass(frozen=True)
class UltimateBounds:
    """Ultimate bounds and settle times of Theorem 1 for one robot.

    mu_D, b_D [m] of (20), (21); W(mu_D) [m^2/s] and T_D [s] of (22); mu_e_theta, b_e_theta [rad]
    of (26), (27); U(mu_e_theta) [rad^2/s] and T_e_theta [s] of (28). D0 [m] and e_theta0 [rad]
    are the initial errors the settle times start from (a robot on its goal at t = 0 has
    e_theta0 from the direction its goal moves in, x_d's tangent for the leader); v_traj_sup
    [m/s] the speed of the point the robot tracks. Values are inf/nan where the premises ((9),
    (14)) fail. ``delta_theta`` is that of (5); ``T_D_from_D0`` [s] the settle time T(D0) of
    the comparison system of (19) (formation_control.core.reference.settle), the re-armed
    promise's for a robot that starts inside (5).
    """

    v_traj_sup: float
    mu_D: float
    b_D: float
    W_mu_D: float
    T_D: float
    mu_e_theta: float
    b_e_theta: float
    U_mu_e_theta: float
    T_e_theta: float
    D0: float
    e_theta0: float
    delta_theta: float = math.nan
    T_D_from_D0: float = math.nan

    @property
    def cos_e_theta0(self) -> float:
        """cos e_theta(0), compared with delta_theta by Assumption 1 (5)."""
        return math.cos(self.e_theta0)

    @property
    def inside_assumption_1(self) -> bool:
        """Whether the robot starts inside (5): cos e_theta(0) >= delta_theta."""
        return not outside_assumption_1(self.e_theta0, self.delta_theta)


def condition_speed_ratio(v_max: float, delta_theta: float, v_traj_sup: float) -> Condition:
    """(9): v_max delta_theta^2 / |v_traj^sup| > 1."""
    ratio = v_max * delta_theta ** 2 / v_traj_sup if v_traj_sup > 0 else math.inf
    return Condition('(9)', 'robot faster than the reference', 'v_max delta^2 / |v_sup|', ratio,
                     '>', '1', 1.0)


def condition_eta_v(eta_v: float, omega_max: float, epsilon: float, v_max: float) -> Condition:
    """(13): eta_v < 2 (omega_max - 2 epsilon) / (3 v_max)."""
    return Condition('(13)', 'gain eta_v small enough for |theta_d_hat| < Omega_max', 'eta_v',
                     eta_v, '<', '2 (w_max - 2 eps) / (3 v_max)',
                     2.0 * (omega_max - 2.0 * epsilon) / (3.0 * v_max))


def condition_omega_margin(omega_margin: float, omega_max: float, epsilon: float) -> Condition:
    """(14): Omega_max < omega_max - epsilon."""
    return Condition('(14)', 'margin left for the feedback term', 'Omega_max', omega_margin, '<',
                     'w_max - eps', omega_max - epsilon)


def condition_formation_radius(size: float, r_min: float) -> Condition:
    """(38): R_f < R_des^min."""
    return Condition('(38)', 'formation smaller than the tightest turn', 'R_f', size, '<',
                     'R_des^min', r_min)


def condition_formation_speed(size: float, r_min: float, v_traj_sup: float,
                              v_max: float) -> Condition:
    """(39): |v_traj^sup| (1 + R_f / R_des^min) < v_max."""
    return Condition('(39)', 'outermost robot fast enough', '|v_sup| (1 + R_f / R_min)',
                     v_traj_sup * (1.0 + size / r_min), '<', 'v_max', v_max)


def distance_bound(v_max: float, v_traj_sup: float, eta_v: float, delta_theta: float,
                   zeta: float, initial_distance: float) -> Tuple[float, float, float, float]:
    """(mu_D [m], b_D [m], W(mu_D) [m^2/s], T_D [s]) of (20), (21), (22)."""
    reach = v_max * delta_theta ** 2 - v_traj_sup
    if reach <= 0.0:
        return math.inf, math.inf, 0.0, math.inf
    mu = (1.0 + zeta) * v_traj_sup / (eta_v * reach)                                 # (20)
    bound = math.sqrt((2.0 + zeta) / (2.0 - zeta)) * mu                              # (21)
    w_mu = zeta * v_traj_sup * reach / (v_max * delta_theta ** 2 + v_traj_sup) * mu  # W(mu_D)
    v0, vb = initial_distance ** 2 / 2.0, bound ** 2 / 2.0
    settle = 0.0 if v0 <= vb else ((v0 - vb) / w_mu if w_mu > 0 else math.inf)     # (22)
    return mu, bound, w_mu, settle


def heading_bound(omega_max: float, omega_margin: float, epsilon: float, eta_omega: float,
                  zeta: float, initial_error: float) -> Tuple[float, float, float, float]:
    """(mu_e [rad], b_e [rad], U(mu_e) [rad^2/s], T_e [s]) of (26), (27), (28)."""
    authority = omega_max - omega_margin
    if authority - epsilon <= 0.0:
        return math.inf, math.inf, 0.0, math.inf
    mu = (1.0 + zeta) / (2.0 * eta_omega) * math.log((authority + epsilon)
                                                     / (authority - epsilon))       # (26)
    bound = math.sqrt((2.0 + zeta) / (2.0 - zeta)) * mu                              # (27)
    u_mu = (authority * math.tanh(eta_omega * mu) - epsilon) * mu                    # U(mu)
    v0, vb = initial_error ** 2 / 2.0, bound ** 2 / 2.0
    settle = 0.0 if v0 <= vb else ((v0 - vb) / u_mu if u_mu > 0 else math.inf)     # (28)
    return mu, bound, u_mu, settle
