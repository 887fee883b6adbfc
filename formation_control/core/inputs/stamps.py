"""Time stamps and headings as messages carry them: the one conversion of each, for the nodes,
the CDR readers and writers, the recorder and the bag reader.

A ROS stamp is (sec, nanosec) (builtin_interfaces/Time); here it is integer nanoseconds. A
planar heading travels as the quaternion (0, 0, sin(yaw / 2), cos(yaw / 2)).
"""
from __future__ import annotations

import math
from typing import Tuple

from formation_control.core._jit import jitable

#: Nanoseconds per second.
NS_PER_S = 1_000_000_000


def to_ns(sec: int, nanosec: int) -> int:
    """(sec, nanosec) of a builtin_interfaces/Time -> integer nanoseconds."""
    return int(sec) * NS_PER_S + int(nanosec)


def from_ns(ns: int) -> Tuple[int, int]:
    """Integer nanoseconds -> (sec, nanosec), nanosec in [0, 1e9)."""
    sec, nanosec = divmod(int(ns), NS_PER_S)
    return sec, nanosec


def stamp_seconds(sec: int, nanosec: int) -> float:
    """(sec, nanosec) -> seconds as a float (what the bag reader's arrays hold)."""
    return float(sec) + float(nanosec) * 1e-9


@jitable
def yaw_of(qx: float, qy: float, qz: float, qw: float) -> float:
    """Yaw [rad] in (-pi, pi] of the quaternion (qx, qy, qz, qw) (roll and pitch ignored)."""
    return math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))


@jitable
def yaw_quaternion(yaw: float) -> Tuple[float, float]:
    """(qz, qw) of the rotation about z by ``yaw`` [rad] (qx = qy = 0)."""
    half = 0.5 * yaw
    return math.sin(half), math.cos(half)
