"""Formation slots: (35), (36) for circular formations, and any shape through local offsets."""
from __future__ import annotations

import math
from typing import Any, Optional, Sequence, Tuple

from formation_control.core._jit import jitable
from formation_control.core.config.errors import ParameterError
from formation_control.core.config.scenario import Slot


@jitable
def slot_goal(leader_x: float, leader_y: float, leader_theta: float, slot_radius: float,
              slot_angle: float) -> Tuple[float, float]:
    """B_i^des of (36): leader position [m] + R_f (cos, sin)(theta_0 + alpha_i) [m]."""
    return (leader_x + slot_radius * math.cos(leader_theta + slot_angle),
            leader_y + slot_radius * math.sin(leader_theta + slot_angle))


def circular_slots(radius: float, angles: Sequence[float]) -> Tuple[Slot, ...]:
    """Slots (R_f, alpha_i) of (35) on a circle of radius ``radius`` [m]."""
    if not math.isfinite(radius) or radius < 0.0:
        raise ParameterError('formation.radius', radius, 'must be a finite number >= 0')
    return tuple(Slot(float(radius), float(angle)) for angle in angles)


def offset_slots(offsets: Sequence[Tuple[float, float]]) -> Tuple[Slot, ...]:
    """Slots of local offsets (x forward, y left) [m] in the leader frame: any shape."""
    return tuple(Slot.from_offset(float(x), float(y)) for x, y in offsets)


def regular_polygon_angles(count: int, first: float = 0.0) -> Tuple[float, ...]:
    """alpha_i = first + 2 pi i / count [rad], the pentagon of Example 2 for count = 5."""
    if count < 1:
        raise ParameterError('count', count, 'must be >= 1')
    return tuple(first + 2.0 * math.pi * i / count for i in range(count))


#: The follower options that change its slot at run time.
SLOT_OPTIONS = ('slot_radius', 'slot_angle', 'slot_offset')


def changed_slot(slot: Slot, changes: Sequence[Tuple[str, Any]]) -> Optional[Slot]:
    """``slot`` after the (name, value) changes of :data:`SLOT_OPTIONS`, in order (other names
    are ignored): ``slot_radius`` R [m], ``slot_angle`` alpha [rad], ``slot_offset`` [x, y] [m]
    in the leader frame. None when nothing changed. The values are the checked ones (the
    follower's option table: finite, in range, two numbers for an offset)."""
    radius, angle = slot.radius, slot.angle
    new_slot: Optional[Slot] = None
    for name, value in changes:
        if name == 'slot_offset':
            new_slot = Slot.from_offset(float(value[0]), float(value[1]))
        elif name == 'slot_radius':
            radius = float(value)
            new_slot = Slot(radius, angle)
        elif name == 'slot_angle':
            angle = float(value)
            new_slot = Slot(radius, angle)
    return new_slot
