"""The checker's odometry read and checked in one compiled call: what its Python path
(``odometry_pose``, ``stamp_problem``, ``pose_problem``, ``yaw_of``) does for a plain message.
What the checker then does with the state (its watches, echoes, views and separation) is its
own Python."""
from __future__ import annotations

from typing import Any, Callable, Sequence, Tuple

import numpy as np

from formation_control.core._jit import jitable
from formation_control.core.inputs.received import pose_usable, stamp_usable
from formation_control.core.inputs.stamps import yaw_of
from formation_control.core.wire.cdr import f64_at, odometry_pose_at

# the outcome codes, as plain ints inside compiled code (compiled.Outcome)
DONE, NOT_READ, REFUSED = 0, 1, 2


@jitable
def odometry_state(data: Any) -> Tuple[int, int, float, float, float]:
    """A nav_msgs/Odometry: (outcome, stamp [ns], x [m], y [m], yaw [rad]); REFUSED when a
    field cannot be used (the stamp, the position, the quaternion)."""
    stamp, at = odometry_pose_at(data)
    if at < 0:
        return NOT_READ, 0, 0.0, 0.0, 0.0
    x, y = f64_at(data, at), f64_at(data, at + 8)
    qx, qy = f64_at(data, at + 24), f64_at(data, at + 32)
    qz, qw = f64_at(data, at + 40), f64_at(data, at + 48)
    if not (stamp_usable(stamp) and pose_usable(x, y, qx, qy, qz, qw)):
        return REFUSED, stamp, x, y, 0.0
    return DONE, stamp, x, y, yaw_of(qx, qy, qz, qw)


def odometry_state_warm_up() -> Tuple[Callable[..., Any], Sequence[Any]]:
    """:func:`odometry_state` and arguments of the types of the node's calls."""
    return odometry_state, (np.frombuffer(b'', np.uint8),)
