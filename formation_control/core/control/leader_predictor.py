"""realtime: the leader pose a follower acts on, carried forward to the follower's own instant.

The newest leader pose, its twist (v, omega) estimated from the last two poses (no extra
topic), carried forward with it to the stamp of the follower's odometry (at most 10 tau ahead),
so that the slot goal and the follower's pose refer to the same instant whatever the delivery
jitter; silent for longer than the timeout, the leader is stale (the follower commands zero and
its estimator (7) restarts when the leader returns). Times: stamps [ns] of the messages, and a
steady clock [ns] for the arrival (a wall-clock step does not make the leader look silent).
rclpy-free: the node wires topics to it.
"""
from __future__ import annotations

import math
from typing import Optional, Tuple

from formation_control.core._jit import jitable
from formation_control.core.floating import hypot
from formation_control.core.pose import Pose
from formation_control.core.control.controller import wrap_to_pi
from formation_control.core.control.kinematics import unicycle_step
from formation_control.core.inputs.stamps import NS_PER_S


@jitable
def carried_forward(pose: Pose, pose_stamp: int, twist: Tuple[float, float], stamp: int,
                    tau: float) -> Pose:
    """``pose`` (stamped ``pose_stamp`` [ns]) carried forward to ``stamp`` [ns] with ``twist``
    (v [m/s], omega [rad/s]) by the exact step (34), between 0 and 10 tau [s] ahead."""
    dt = min(max((stamp - pose_stamp) / NS_PER_S, 0.0), 10.0 * tau)
    return unicycle_step(pose[0], pose[1], pose[2], twist[0], twist[1], dt)


class LeaderPredictor:
    """The leader as one follower knows it: pose [m, m, rad], stamp [ns], twist [m/s, rad/s].

    ``v_max``, ``omega_max`` [m/s, rad/s]: a twist estimate beyond twice these is not taken;
    ``tau`` [s]: the sample time (a pose is carried at most 10 tau ahead); ``timeout`` [s]:
    older than this (by the steady clock) the leader is stale.
    """

    def __init__(self, v_max: float, omega_max: float, tau: float, timeout: float) -> None:
        self.v_max, self.omega_max, self.tau, self.timeout = v_max, omega_max, tau, timeout
        #: the newest leader pose, its stamp [ns] and its arrival on the steady clock [ns]
        self.pose: Optional[Pose] = None
        self.stamp: Optional[int] = None
        self.arrival: Optional[int] = None
        #: (v, omega) from the last two poses, None until two plausible ones came
        self.twist: Optional[Tuple[float, float]] = None

    def offer(self, pose: Pose, stamp: int, now: int) -> bool:
        """A leader pose stamped ``stamp`` [ns], arrived at ``now`` [ns, steady clock]. True
        when it ends a silence longer than the timeout (the estimator (7) must restart)."""
        came_back = self.arrival is not None and self.stale(now)
        self._twist_from(pose, stamp)
        self.pose, self.stamp, self.arrival = pose, stamp, now
        return came_back

    def stale(self, now: int) -> bool:
        """No pose yet, or the newest arrived longer than the timeout before ``now`` [ns]."""
        if self.arrival is None:
            return True
        return bool(now - self.arrival > self.timeout * NS_PER_S)

    def at(self, stamp: int) -> Pose:
        """The newest pose carried forward to ``stamp`` [ns] with the twist (between 0 and
        10 tau ahead); the pose itself while there is no twist. Needs a pose."""
        assert self.pose is not None
        if self.stamp is None or self.twist is None:
            return self.pose
        return carried_forward(self.pose, self.stamp, self.twist, stamp, self.tau)

    def _twist_from(self, pose: Pose, stamp: int) -> None:
        """(v, omega) from the previous pose to ``pose``, when 0 < dt < 0.5 s and within twice
        the limits."""
        if self.pose is None or self.stamp is None:
            return
        dt = (stamp - self.stamp) / NS_PER_S
        if not 0.0 < dt < 0.5:
            return
        dx, dy = pose[0] - self.pose[0], pose[1] - self.pose[1]
        forward = dx * math.cos(self.pose[2]) + dy * math.sin(self.pose[2])
        v = math.copysign(hypot(dx, dy), forward) / dt
        w = wrap_to_pi(pose[2] - self.pose[2]) / dt
        if abs(v) <= 2.0 * self.v_max and abs(w) <= 2.0 * self.omega_max:
            self.twist = (v, w)
