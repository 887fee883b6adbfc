"""Slots (35), (36) and arbitrary offsets."""
import math

from numpy.testing import assert_allclose

from formation_control.core.control.slots import (circular_slots, offset_slots,
                                                  regular_polygon_angles, slot_goal)


def test_eq35_local_position():
    (slot,) = circular_slots(2.0, [math.pi / 2])
    assert_allclose(slot.offset, (0.0, 2.0), atol=1e-15)


def test_eq36_global_goal_rotates_with_leader():
    # leader at (1, 2) heading pi/2; slot alpha = 0 (ahead) lies at (1, 4)
    assert_allclose(slot_goal(1.0, 2.0, math.pi / 2, 2.0, 0.0), (1.0, 4.0), atol=1e-15)
    # alpha = pi/2 (left of the leader) lies at (-1, 2)
    assert_allclose(slot_goal(1.0, 2.0, math.pi / 2, 2.0, math.pi / 2), (-1.0, 2.0), atol=1e-15)


def test_offsets_are_equivalent_to_polar():
    (slot,) = offset_slots([(1.0, -1.0)])
    assert_allclose((slot.radius, slot.angle), (math.sqrt(2), -math.pi / 4))
    assert_allclose(slot_goal(0.0, 0.0, 0.3, slot.radius, slot.angle),
                    (math.cos(0.3) + math.sin(0.3), math.sin(0.3) - math.cos(0.3)))


def test_pentagon_angles_example2():
    assert_allclose(regular_polygon_angles(5), [0, 2 * math.pi / 5, 4 * math.pi / 5,
                                                6 * math.pi / 5, 8 * math.pi / 5])
