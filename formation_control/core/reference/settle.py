"""A settle time that counts the turn: the time D takes from any distance to b_D once the robot
is inside Assumption 1 (5), and the promise re-armed from the last instant it was outside.

Theorem 1 takes cos e_theta >= delta_theta from t = 0 on. A robot that starts facing away from
its goal (or is turned away later: a cusp, a goal passing close by) first turns, while D may
grow, and the settle time (22) does not count that time. The promise that holds is re-armed:

    T_D_rearmed = t_x + T(D(t_x)),

t_x the last instant with cos e_theta < delta_theta (0 if never). After t_x, (5) holds, and so
does (19): with cos^2 e_theta >= delta_theta^2 and v_traj^L <= |v_traj^sup|,

    dD/dt <= -g(D),   g(D) = v_max delta_theta^2 eta_v D / (1 + eta_v D) - |v_traj^sup|.

g increases with D, so by the comparison lemma D(t) <= y(t), where y' = -g(y) and
y(t_x) = D(t_x). y falls monotonically to y* = |v_sup| / c (g(y*) = 0), c = eta_v (v_max
delta_theta^2 - |v_sup|) > 0 by (9), and passes b_D > y* (b_D = (1 + zeta) sqrt((2 + zeta) /
(2 - zeta)) y*, (20), (21)) after

    T(D0) = int_{b_D}^{D0} dy / g(y)
          = [(1 + eta_v y*) ln((D0 - y*) / (b_D - y*)) + eta_v (D0 - b_D)] / c,

0 when D0 <= b_D. T is the exact time of the comparison system, so never longer than (22):
(22) divides V_D(D0) - V_D(b_D) by the smallest decay rate W(mu_D) along the way, T by the
actual one at each D. On the paper's Examples it is 10^4 times shorter.

Pure and compiled (numba) into the simulator's kernel; the checker uses the same function.
"""
from __future__ import annotations

import math
from typing import Any, Dict, Optional

from formation_control.core._jit import jitable


@jitable
def settle_time_from(distance: float, v_max: float, v_traj_sup: float, eta_v: float,
                     delta_theta: float, bound_D: float) -> float:
    """T(D) [s]: how long D takes from ``distance`` [m] to b_D = ``bound_D`` [m] while (5)
    holds, by the comparison system of (19) (see the module docstring).

    ``v_max`` [m/s], ``v_traj_sup`` [m/s] the speed of the point tracked, ``eta_v`` [1/m] of
    (11), ``delta_theta`` of (5). 0 when ``distance`` <= b_D; inf when (9) fails or b_D is not
    above the equilibrium y* (nothing to settle into).
    """
    if not distance > bound_D:
        return 0.0
    reach = v_max * delta_theta * delta_theta - v_traj_sup
    if not reach > 0.0:                                     # (9) fails
        return math.inf
    rate = eta_v * reach                                    # c [1/s]
    equilibrium = v_traj_sup / rate                         # y* [m]
    if not bound_D > equilibrium:
        return math.inf
    return ((1.0 + eta_v * equilibrium) * math.log((distance - equilibrium)
                                                   / (bound_D - equilibrium))
            + eta_v * (distance - bound_D)) / rate


@jitable
def outside_assumption_1(e_theta: float, delta_theta: float) -> bool:
    """Whether the robot is outside Assumption 1 (5): cos e_theta < delta_theta (the branch
    e_theta in (-pi/2, pi/2) that the analysis of (23)-(28) works on)."""
    return math.cos(e_theta) < delta_theta


class RearmedPromise:
    """The re-armed promise of one robot, worked out live from the states a watcher sees
    (the checker): each state's time t [s], D [m] and cos e_theta; outside (5) it is armed
    again at t + T(D) and what broke it before is forgotten.

    ``bound_D`` b_D [m], ``v_max`` [m/s], ``v_traj_sup`` [m/s] of the point tracked,
    ``eta_v`` [1/m], ``delta_theta`` of (5): as :func:`settle_time_from` takes them.
    """

    def __init__(self, bound_D: float, v_max: float, v_traj_sup: float, eta_v: float,
                 delta_theta: float) -> None:
        self.bound_D, self.v_max, self.v_traj_sup = bound_D, v_max, v_traj_sup
        self.eta_v, self.delta_theta = eta_v, delta_theta
        #: the last instant outside (5) [s] (None: never), and T_D_rearmed [s]
        self.last_outside: Optional[float] = None
        self.armed_at = math.nan
        #: since the last arming: the first instant [s] D was above b_D after armed_at, and
        #: the largest D [m] after armed_at
        self.broken_at: Optional[float] = None
        self.peak_after = 0.0
        self.latest = math.nan
        self.armings = 0

    def offer(self, t: float, distance: float, cos_e_theta: float) -> bool:
        """One state; True when it breaks the promise (the first D above b_D after
        T_D_rearmed since the last arming)."""
        if not (math.isfinite(t) and math.isfinite(distance)):
            return False
        self.latest = t
        outside = cos_e_theta < self.delta_theta
        if outside or self.armings == 0:
            if outside:
                self.last_outside = t
            self.armed_at = t + settle_time_from(distance, self.v_max, self.v_traj_sup,
                                                 self.eta_v, self.delta_theta, self.bound_D)
            self.broken_at, self.peak_after = None, 0.0
            self.armings += 1
        if t < self.armed_at:
            return False
        self.peak_after = max(self.peak_after, distance)
        if distance > self.bound_D and self.broken_at is None:
            self.broken_at = t
            return True
        return False

    @property
    def held(self) -> str:
        """'yes' (D <= b_D at every state from T_D_rearmed on), 'no', or '' (not reached)."""
        if not self.latest >= self.armed_at:
            return ''
        return 'no' if self.broken_at is not None else 'yes'

    def to_dict(self) -> Dict[str, Any]:
        """JSON-ready (a checker summary's ``promise``)."""
        finite = math.isfinite(self.armed_at)
        return {'b_D': self.bound_D, 'T_D_rearmed': self.armed_at if finite else None,
                'last_outside_5': self.last_outside, 'held': self.held or None,
                'broken_at': self.broken_at, 'max_D_after': self.peak_after if self.held
                else None, 'armings': self.armings}
