"""The checker's command as one compiled call: a stamped command's CDR bytes read (what
``cdr_readers.twist_stamped`` reads) and judged against w_max (3) and the wheel limit (1)
(what ``CommandJudge`` judges a finite command by: ``abs(omega) > omega_max`` and
``clamp_wheels``' saturated flag). Whose command it is, the counts and the episodes stay with
the checker's Python (``nodes.checker.command_watch``)."""
from __future__ import annotations

import math
from typing import Any, Callable, Sequence, Tuple

from formation_control.core._jit import jitable
from formation_control.core.control.kinematics import clamp_wheels
from formation_control.core.hot_path.outcome import DONE, NO_MESSAGE, NOT_READ, REFUSED
from formation_control.core.wire.cdr import f64_at, header_doubles


@jitable
def judged_command(data: Any, omega_max: float, wheel_radius: float, wheel_base: float,
                   max_wheel_speed: float) -> Tuple[int, int, float, float, bool, bool]:
    """A geometry_msgs/TwistStamped: (outcome, stamp [ns], v [m/s], omega [rad/s], over w_max
    (|omega| > ``omega_max`` [rad/s], (3)), saturated (a wheel of (1) beyond
    ``max_wheel_speed`` [rad/s], for ``wheel_radius``, ``wheel_base`` [m])). NOT_READ when it
    is not plain CDR of a TwistStamped; REFUSED when v or omega is not finite (the Python path
    counts it)."""
    stamp, at = header_doubles(data, 6)
    if at < 0:
        return NOT_READ, 0, 0.0, 0.0, False, False
    v, omega = f64_at(data, at), f64_at(data, at + 40)
    if not (math.isfinite(v) and math.isfinite(omega)):
        return REFUSED, stamp, v, omega, False, False
    saturated = clamp_wheels(v, omega, wheel_radius, wheel_base, max_wheel_speed)[4]
    return DONE, stamp, v, omega, abs(omega) > omega_max, saturated


def judged_command_warm_up(limits: Tuple[float, float, float, float] = (1.0, 0.03, 0.1, 10.0)
                           ) -> Tuple[Callable[..., Any], Sequence[Any]]:
    """:func:`judged_command` and arguments of the types of the checker's calls (``limits``:
    omega_max, wheel radius, wheel base, max wheel speed)."""
    return judged_command, (NO_MESSAGE, *limits)
