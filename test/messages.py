"""The test suite's messages, made one way: stamps, odometry and its CDR (every tier imports
these instead of a copy of its own)."""
from __future__ import annotations

import math
from typing import Any, Optional, Sequence

from nav_msgs.msg import Odometry
from rclpy.serialization import serialize_message

NS_PER_S = 1_000_000_000


def stamp(msg: Any, ns: int) -> None:
    """Stamp ``msg`` (a message with a header, or a header) at ``ns`` [ns]."""
    header = getattr(msg, 'header', msg)
    header.stamp.sec, header.stamp.nanosec = divmod(int(ns), NS_PER_S)


def odometry(ns: int = 0, x: float = 0.0, y: float = 0.0, yaw: float = 0.0,
             q: Optional[Sequence[float]] = None, frame: str = '', child: str = '',
             v: float = 0.0, omega: float = 0.0) -> Odometry:
    """An Odometry at ``ns`` [ns]: pose (x, y [m], heading ``yaw`` [rad], or the quaternion
    ``q`` = (x, y, z, w) as given), frames, and twist (v [m/s], omega [rad/s])."""
    msg = Odometry()
    stamp(msg, ns)
    msg.header.frame_id, msg.child_frame_id = frame, child
    p, o = msg.pose.pose.position, msg.pose.pose.orientation
    p.x, p.y = x, y
    o.x, o.y, o.z, o.w = q if q is not None else (0.0, 0.0, math.sin(yaw / 2),
                                                  math.cos(yaw / 2))
    msg.twist.twist.linear.x, msg.twist.twist.angular.z = v, omega
    return msg


def odometry_cdr(t_ns: int, x: float = 1.0, y: float = 2.0,
                 q: Sequence[float] = (0.0, 0.0, 0.0, 1.0), sec: Optional[int] = None,
                 nanosec: Optional[int] = None) -> bytes:
    """The CDR of an Odometry at ``t_ns`` [ns] (or with the raw ``sec``, ``nanosec`` a
    hostile stamp needs: negative, out of range)."""
    msg = odometry(t_ns, x, y, q=q)
    if sec is not None:
        msg.header.stamp.sec = sec
    if nanosec is not None:
        msg.header.stamp.nanosec = nanosec
    return bytes(serialize_message(msg))
