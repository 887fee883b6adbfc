"""The package's one pose type: (x [m], y [m], theta [rad]) in a named frame's plane; theta is
the continuous heading unless a function says it is wrapped."""
from __future__ import annotations

from typing import NamedTuple, Tuple

#: (x [m], y [m], theta [rad])
Pose = Tuple[float, float, float]


class StampedPose(NamedTuple):
    """A pose as a message carries it (odometry, a leader pose): its stamp [ns], the position
    x, y [m] in the message's frame and the orientation quaternion (qx, qy, qz, qw). The plane's
    package has no use for z."""

    stamp: int
    x: float
    y: float
    qx: float
    qy: float
    qz: float
    qw: float


class StampedTwist(NamedTuple):
    """A stamped command: its stamp [ns], v = linear.x [m/s] and omega = angular.z [rad/s] (a
    differential drive has no other component)."""

    stamp: int
    v: float
    omega: float
