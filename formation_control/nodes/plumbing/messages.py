"""Message helpers of the node layer: stamps and headings of rclpy messages, checks on
received values."""
from __future__ import annotations

import math

from builtin_interfaces.msg import Time as TimeMsg
from geometry_msgs.msg import Quaternion

from formation_control.core.inputs.stamps import from_ns, to_ns, yaw_of, yaw_quaternion


def ns_to_step(stamp_ns: int, tau_ns: int) -> int:
    """Step index k of a stamp t_k = k tau [ns]."""
    return int(round(stamp_ns / tau_ns))


def stamp_ns(stamp: TimeMsg) -> int:
    """builtin_interfaces/Time -> integer nanoseconds."""
    return to_ns(stamp.sec, stamp.nanosec)


def time_msg(ns: int) -> TimeMsg:
    """Integer nanoseconds -> builtin_interfaces/Time."""
    sec, nanosec = from_ns(ns)
    return TimeMsg(sec=sec, nanosec=nanosec)


def yaw_to_quaternion(yaw: float) -> Quaternion:
    """Rotation about z by ``yaw`` [rad]."""
    qz, qw = yaw_quaternion(yaw)
    return Quaternion(x=0.0, y=0.0, z=qz, w=qw)


def quaternion_to_yaw(q: Quaternion) -> float:
    """Yaw [rad] in (-pi, pi] of a quaternion (any roll/pitch ignored)."""
    return yaw_of(q.x, q.y, q.z, q.w)


def finite(*values: float) -> bool:
    """True when every value is a finite float."""
    return all(math.isfinite(v) for v in values)
