"""Message helpers of the node layer: stamps and headings of rclpy messages, checks on
received values, and a node's clock read in nanoseconds.

``Clock.now()`` builds a ``Time`` and reads through the clock's lock (about 2.5 us). While a
node's clock is ROS time with no /clock override (``use_sim_time`` false: a realtime run), rcl
reads the system's ``CLOCK_REALTIME``, which is what ``time.time_ns()`` reads (about 0.05 us):
:class:`ClockNow` reads that. The recorder stamps every message it receives so, and robot_sim
each step of its timer.
"""
from __future__ import annotations

import math
import time

from builtin_interfaces.msg import Time as TimeMsg
from geometry_msgs.msg import Quaternion
from rclpy.clock import Clock, ClockType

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


#: Calls between two looks at whether the clock follows /clock: a ``use_sim_time`` set while
#: the node runs takes effect within them.
LOOK_EVERY = 1000


class ClockNow:
    """``now()`` is ``clock.now().nanoseconds`` [ns], read as ``time.time_ns()`` while the
    clock is the system's (a ROS clock with no /clock override, or a system clock)."""

    def __init__(self, clock: Clock) -> None:
        self.clock = clock
        self._left = 0
        self._system = False

    def __call__(self) -> int:
        self._left -= 1
        if self._left < 0:
            self._left = LOOK_EVERY
            kind = self.clock.clock_type
            self._system = kind == ClockType.SYSTEM_TIME or (
                kind == ClockType.ROS_TIME and not getattr(self.clock, 'ros_time_is_active',
                                                           True))
        if self._system:
            return time.time_ns()
        return self.clock.now().nanoseconds
