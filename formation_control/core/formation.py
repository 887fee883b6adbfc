"""Formation slots: (35), (36) for circular formations, and any shape through local offsets."""
from __future__ import annotations

import math
from typing import Any, Optional, Sequence, Tuple

from formation_control.core._jit import jitable
from formation_control.core.errors import ParameterError
from formation_control.core.params import Slot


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


def changed_slot(slot: Slot, changes: Sequence[Tuple[str, Any]]) -> Tuple[Optional[Slot], str]:
    """A run-time change of ``slot`` by (name, value) pairs of :data:`SLOT_OPTIONS` (others are
    ignored): ``slot_radius`` R [m] in [0, 1e6], ``slot_angle`` alpha [rad] within 4 pi,
    ``slot_offset`` [x, y] [m] in the leader frame. Returns (the new slot, '') — None when
    nothing changed — or (None, why) for the first value refused (the old slot stays)."""
    radius, angle = slot.radius, slot.angle
    new_slot: Optional[Slot] = None
    for name, value in changes:
        if name not in SLOT_OPTIONS:
            continue
        values = value if name == 'slot_offset' else [value]
        values = list(values) if isinstance(values, (list, tuple)) or hasattr(
            values, 'tolist') else []
        numbers = [float(v) for v in values
                   if isinstance(v, (int, float)) and not isinstance(v, bool)]
        if len(numbers) != len(values) or not values or not all(
                math.isfinite(v) for v in numbers):
            return None, f'{name} = {value!r}: must be finite number(s)'
        if name == 'slot_offset':
            if len(numbers) != 2:
                return None, f'slot_offset = {values}: must be two numbers [x, y] in m'
            new_slot = Slot.from_offset(numbers[0], numbers[1])
        elif name == 'slot_radius':
            if not 0.0 <= numbers[0] <= 1e6:
                return None, f'slot_radius = {numbers[0]}: must be in [0, 1e6] m'
            radius = numbers[0]
            new_slot = Slot(radius, angle)
        else:
            if abs(numbers[0]) > 4.0 * math.pi:
                return None, f'slot_angle = {numbers[0]}: must be in [-4 pi, 4 pi] rad'
            angle = numbers[0]
            new_slot = Slot(radius, angle)
    return new_slot, ''
