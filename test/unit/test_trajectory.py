"""Reference trajectories: derivatives, curvature (38), |v_traj^sup|, the waypoint spline."""
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from formation_control.core.config.errors import ParameterError
from formation_control.core.config.scenario import TrajectoryParams
from formation_control.core.reference.factory import make_trajectory
from formation_control.core.reference.path import (max_speed, min_radius_of_curvature,
                                                   radius_of_curvature, speed)

KINDS = [
    TrajectoryParams('ellipse', (1.0, -2.0), semi_axes=(10.0, 6.0), period=200.0),
    TrajectoryParams('circle', (0.0, 0.0), radius=10.0, period=200.0),
    TrajectoryParams('lemniscate', (0.0, 0.0), semi_axes=(8.0, 4.0), period=300.0),
    TrajectoryParams('waypoints', waypoints=((0.0, 0.0), (10.0, 0.0), (12.0, 8.0),
                                             (0.0, 10.0)), speed=0.2),
]


@pytest.mark.parametrize('params', KINDS, ids=lambda p: p.type)
def test_derivatives_match_finite_differences(params):
    traj = make_trajectory(params)
    t = np.linspace(1.0, traj.period - 1.0, 37)
    h = 1e-4
    xp, yp = traj.position(t + h)
    xm, ym = traj.position(t - h)
    vx, vy = traj.velocity(t)
    assert_allclose(vx, (xp - xm) / (2 * h), atol=1e-6)
    assert_allclose(vy, (yp - ym) / (2 * h), atol=1e-6)
    vxp, vyp = traj.velocity(t + h)
    vxm, vym = traj.velocity(t - h)
    ax, ay = traj.acceleration(t)
    assert_allclose(ax, (vxp - vxm) / (2 * h), atol=1e-6)
    assert_allclose(ay, (vyp - vym) / (2 * h), atol=1e-6)


@pytest.mark.parametrize('params', KINDS, ids=lambda p: p.type)
def test_closed(params):
    traj = make_trajectory(params)
    assert_allclose(traj.position(0.0), traj.position(traj.period), atol=1e-9)


def test_ellipse_eq38_and_speed():
    traj = make_trajectory(KINDS[0])
    # R_min = b^2 / a at the ends of the major axis; |v_sup| = a 2 pi / T
    r_min, t_min = min_radius_of_curvature(traj)
    assert_allclose(r_min, 36.0 / 10.0, rtol=1e-9)
    assert_allclose(math.cos(2 * math.pi * t_min / 200.0) ** 2, 1.0, atol=1e-9)
    assert_allclose(max_speed(traj)[0], 10.0 * 2 * math.pi / 200.0, rtol=1e-12)


def test_example3_values():
    traj = make_trajectory(TrajectoryParams('ellipse', semi_axes=(10.0, 5.0), period=360.0))
    assert_allclose(min_radius_of_curvature(traj)[0], 2.5, rtol=1e-9)
    assert_allclose(max_speed(traj)[0], math.pi / 18, rtol=1e-12)


def test_circle_curvature_constant():
    traj = make_trajectory(KINDS[1])
    assert_allclose(radius_of_curvature(traj, np.linspace(0, 200, 11)), 10.0, rtol=1e-12)


def test_waypoint_spline_constant_speed_through_points():
    params = KINDS[3]
    traj = make_trajectory(params)
    assert_allclose(speed(traj, np.linspace(0, traj.period, 101)), 0.2, rtol=1e-9)
    x, y = traj.position(0.0)
    assert_allclose((x, y), (0.0, 0.0), atol=1e-12)
    # every waypoint lies on the curve
    t = np.linspace(0, traj.period, 200_001)
    px, py = traj.position(t)
    for wx, wy in params.waypoints:
        assert np.min(np.hypot(px - wx, py - wy)) < 1e-4


def test_waypoints_need_three_distinct_points():
    with pytest.raises(ParameterError, match='trajectory.waypoints'):
        TrajectoryParams('waypoints', waypoints=((0.0, 0.0), (1.0, 0.0)), speed=0.1)
    with pytest.raises(ParameterError, match='consecutive'):
        TrajectoryParams('waypoints', waypoints=((0.0, 0.0), (0.0, 0.0), (1.0, 1.0)), speed=0.1)


def test_unknown_type_refused():
    with pytest.raises(ParameterError, match='trajectory.type.*one of'):
        TrajectoryParams('spiral')


def test_the_closed_spline_solves_its_cyclic_system_in_linear_time():
    """The same second derivatives as a dense solve, for 3 to 500 knots; 10 000 in a fraction
    of a second (the dense solve of 1e4 x 1e4 took 1.6 GB)."""
    import time
    from formation_control.core.reference.trajectory import cyclic_tridiagonal
    rng = np.random.default_rng(3)
    for n in (3, 4, 17, 500):
        h = rng.uniform(0.1, 3.0, n)
        before = np.roll(h, 1)
        rhs = rng.normal(size=n)
        dense = np.zeros((n, n))
        for i in range(n):
            dense[i, (i - 1) % n] += before[i]
            dense[i, i] += 2.0 * (before[i] + h[i])
            dense[i, (i + 1) % n] += h[i]
        assert_allclose(cyclic_tridiagonal(before, 2.0 * (before + h), h, rhs),
                        np.linalg.solve(dense, rhs), rtol=0, atol=1e-12)
    h = rng.uniform(0.1, 3.0, 10_000)
    start = time.process_time()
    cyclic_tridiagonal(np.roll(h, 1), 2.0 * (np.roll(h, 1) + h), h, rng.normal(size=h.size))
    assert time.process_time() - start < 1.0
