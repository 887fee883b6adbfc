"""A received pose read and checked in one compiled call: what the Python path
(``cdr_readers.odometry_pose`` / ``pose_stamped``, ``stamp_problem``, ``pose_problem``,
``yaw_of``) does for a plain message. The checker compiles it as it is (its odometry); the
follower's paths (:mod:`formation_control.core.hot_path.follower_path`) build on it."""
from __future__ import annotations

from typing import Any, Callable, Sequence, Tuple

from formation_control.core._jit import jitable
from formation_control.core.hot_path.outcome import DONE, NO_MESSAGE, NOT_READ, REFUSED
from formation_control.core.inputs.received import pose_usable, stamp_usable
from formation_control.core.inputs.stamps import yaw_of
from formation_control.core.wire.cdr import f64_at, header_doubles, odometry_pose_at


@jitable
def received_pose(data: Any, odometry: bool) -> Tuple[int, int, float, float, float]:
    """A nav_msgs/Odometry (``odometry``) or a geometry_msgs/PoseStamped: (outcome, stamp
    [ns], x [m], y [m], yaw [rad]) as given; REFUSED when a field cannot be used (the stamp,
    the position, the quaternion)."""
    stamp, at = odometry_pose_at(data) if odometry else header_doubles(data, 7)
    if at < 0:
        return NOT_READ, 0, 0.0, 0.0, 0.0
    x, y = f64_at(data, at), f64_at(data, at + 8)
    qx, qy = f64_at(data, at + 24), f64_at(data, at + 32)
    qz, qw = f64_at(data, at + 40), f64_at(data, at + 48)
    if not (stamp_usable(stamp) and pose_usable(x, y, qx, qy, qz, qw)):
        return REFUSED, stamp, 0.0, 0.0, 0.0
    return DONE, stamp, x, y, yaw_of(qx, qy, qz, qw)


def received_pose_warm_up() -> Tuple[Callable[..., Any], Sequence[Any]]:
    """:func:`received_pose` and arguments of the types of the checker's calls."""
    return received_pose, (NO_MESSAGE, True)
