"""Wheel map (1), limits (3), clamp and the exact step of (34) against hand-computed values."""
import math

import pytest
from numpy.testing import assert_allclose

from formation_control.core.config.errors import ParameterError
from formation_control.core.control.kinematics import (body_velocity, clamp_wheels, unicycle_step,
                                                       wheel_speeds)
from formation_control.core.config.scenario import RobotParams

R, L, WMAX = 0.02, 0.09, 52.0


def test_wheel_map_eq1():
    # v = R/2 (wr + wl), w = R/L (wr - wl)
    assert_allclose(body_velocity(30.0, 10.0, R, L), (0.4, 0.02 * 20 / 0.09))


def test_wheel_map_inverse_round_trip():
    wr, wl = wheel_speeds(0.3, 2.0, R, L)
    assert_allclose((wr, wl), (0.3 / R + 2.0 * L / (2 * R), 0.3 / R - 2.0 * L / (2 * R)))
    assert_allclose(body_velocity(wr, wl, R, L), (0.3, 2.0))


def test_limits_eq3_table1():
    robot = RobotParams(R, L, WMAX)
    assert_allclose(robot.v_max, 0.52)
    assert_allclose(robot.omega_max, 0.02 * 52 / 0.09)
    assert RobotParams(R, L, WMAX, 0.52, 11.5).omega_max == 11.5


def test_limits_above_eq3_refused():
    with pytest.raises(ParameterError, match='robot.max_angular_speed.*wheel limit'):
        RobotParams(R, L, WMAX, 0.52, 12.0)
    with pytest.raises(ParameterError, match='robot.wheel_radius'):
        RobotParams(-1.0, L, WMAX)


def test_clamp_inside_limits_is_identity():
    v, w, wr, wl, sat = clamp_wheels(0.2, 1.0, R, L, WMAX)
    assert (v, w, sat) == (0.2, 1.0, False)
    assert_allclose((wr, wl), wheel_speeds(0.2, 1.0, R, L))


def test_clamp_clips_each_wheel_and_maps_back():
    # v = 0.5, w = 5: wr = 25 + 11.25 = 36.25 -> fine; wl = 13.75; use w = 10: wr = 47.5
    v, w, wr, wl, sat = clamp_wheels(0.5, 10.0, R, L, 40.0)
    assert sat
    assert_allclose((wr, wl), (47.5, 2.5))
    assert_allclose((v, w), body_velocity(40.0, 2.5, R, L))


def test_exact_step_straight_line():
    assert_allclose(unicycle_step(1.0, 2.0, math.pi / 2, 0.5, 0.0, 0.1), (1.0, 2.05, math.pi / 2),
                    atol=1e-15)


def test_exact_step_arc():
    # quarter circle of radius 1 from the origin heading +x, turning left
    x, y, th = unicycle_step(0.0, 0.0, 0.0, math.pi / 2, math.pi / 2, 1.0)
    assert_allclose((x, y, th), (1.0, 1.0, math.pi / 2), atol=1e-12)


def test_exact_step_heading_not_wrapped():
    assert_allclose(unicycle_step(0.0, 0.0, 3.1, 0.0, 1.0, 0.1)[2], 3.2)
