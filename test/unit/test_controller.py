"""Controller (4), (7), (11), (12) and the discrete-time contract of DESIGN.md section 2."""
import math

from numpy.testing import assert_allclose

from formation_control.core.control.controller import (TrackingController, tracking_command,
                                                       unwrap_against, wrap_to_pi)

VMAX, WMAX, EV, EW, OM, TAU = 0.52, 11.5, 10.0, 10.0, 7.9, 0.01


def command(goal, pose, prev=math.nan):
    return tracking_command(goal[0], goal[1], pose[0], pose[1], pose[2], prev, VMAX, WMAX, EV,
                            EW, OM, TAU, math.inf)


def test_wrap_to_pi_half_open_interval():
    assert_allclose([wrap_to_pi(a) for a in (0.0, math.pi, -math.pi, 3 * math.pi / 2, 7.0)],
                    [0.0, math.pi, math.pi, -math.pi / 2, 7.0 - 2 * math.pi])


def test_unwrap_against_reference():
    assert_allclose(unwrap_against(-3.0, 3.0), 2 * math.pi - 3.0)
    assert_allclose(unwrap_against(0.1, 4 * math.pi), 4 * math.pi + 0.1)


def test_first_step_hand_values_eq11_eq12():
    # goal (1, 1) from the origin heading 0: D = sqrt 2, theta_d = pi/4, e_theta = pi/4
    v, w, dist, e_th, th_d, th_hat = command((1.0, 1.0), (0.0, 0.0, 0.0))
    d = math.sqrt(2.0)
    assert_allclose(dist, d)
    assert_allclose((th_d, e_th, th_hat), (math.pi / 4, math.pi / 4, 0.0))
    assert_allclose(v, VMAX * math.cos(math.pi / 4) * EV * d / (1 + EV * d))
    assert_allclose(w, (WMAX - OM) * math.tanh(EW * math.pi / 4))


def test_backward_difference_eq7():
    prev = 0.2
    v, w, dist, e_th, th_d, th_hat = command((1.0, 1.0), (0.0, 0.0, 0.0), prev)
    assert_allclose(th_hat, (math.pi / 4 - prev) / TAU)
    assert_allclose(w, (WMAX - OM) * math.tanh(EW * math.pi / 4) + th_hat)


def test_unwrap_continues_past_pi():
    # previous theta_d just below pi, new direction just past -pi: theta_d continues above pi
    prev = math.pi - 0.01
    _, _, _, _, th_d, th_hat = command((-1.0, -0.005), (0.0, 0.0, math.pi), prev)
    assert th_d > math.pi
    assert_allclose(th_hat, (th_d - prev) / TAU)
    assert abs(th_hat) < 2.0


def test_first_step_unwrapped_against_heading():
    # heading 4 pi: e_theta must start in (-pi, pi]
    _, _, _, e_th, th_d, _ = command((1.0, 0.0), (0.0, 0.0, 4 * math.pi))
    assert_allclose((th_d, e_th), (4 * math.pi, 0.0), atol=1e-12)


def test_backwards_driving_when_goal_behind():
    v, *_ = command((-1.0, 0.0), (0.0, 0.0, 0.0))
    # e_theta = pi: cos = -1, the robot backs up (11)
    assert v < 0


def test_singular_point_clears_memory():
    v, w, dist, e_th, th_d, th_hat = command((0.0, 0.0), (0.0, 0.0, 1.0), 0.3)
    assert (v, w, e_th, th_hat) == (0.0, 0.0, 0.0, 0.0)
    assert math.isnan(th_d)


def test_stateful_wrapper_and_reset():
    ctrl = TrackingController(VMAX, WMAX, EV, EW, OM, TAU)
    first = ctrl.command(1.0, 1.0, 0.0, 0.0, 0.0)
    assert first.theta_d_hat == 0.0 and ctrl.theta_d_prev == first.theta_d
    second = ctrl.command(1.0, 1.1, 0.0, 0.0, 0.0)
    assert second.theta_d_hat != 0.0
    ctrl.reset()
    assert ctrl.command(1.0, 1.2, 0.0, 0.0, 0.0).theta_d_hat == 0.0


def test_rate_limit_keeps_omega_within_omega_max_on_a_direction_jump():
    from formation_control.core.control.controller import TrackingController
    free = TrackingController(0.52, 11.5, 10.0, 10.0, 7.9, 0.01)
    limited = TrackingController(0.52, 11.5, 10.0, 10.0, 7.9, 0.01, rate_limit=7.9)
    for ctrl in (free, limited):
        ctrl.command(1.0, 0.0, 0.0, 0.0, 0.0)            # goal ahead: theta_d = 0
    jump_free = free.command(0.0, 1.0, 0.0, 0.0, 0.0)     # goal to the left: +pi/2 in 10 ms
    jump_limited = limited.command(0.0, 1.0, 0.0, 0.0, 0.0)
    assert abs(jump_free.omega) > 11.5                     # the paper's (12): 157 rad/s + ...
    assert jump_limited.theta_d_hat == 7.9
    assert abs(jump_limited.omega) <= 11.5
    assert jump_limited.v == jump_free.v and jump_limited.e_theta == jump_free.e_theta


def test_the_clip_keeps_the_memory_unclipped_and_changes_only_omega():
    """(7) then the clip: theta_d of (4) is remembered as computed, the clipped estimate
    enters (12), and v, D, e_theta are those of the paper's law."""
    prev = 0.0
    paper = command((0.0, 1.0), (0.0, 0.0, 0.0), prev)
    clipped = tracking_command(0.0, 1.0, 0.0, 0.0, 0.0, prev, VMAX, WMAX, EV, EW, OM, TAU, OM)
    assert clipped[4] == paper[4] == math.pi / 2            # the memory: unclipped theta_d
    assert paper[5] == math.pi / 2 / TAU and clipped[5] == OM
    assert clipped[:4:2] == paper[:4:2] and clipped[3] == paper[3]    # v, D, e_theta
    assert_allclose(clipped[1], min(WMAX, (WMAX - OM) * math.tanh(EW * math.pi / 2) + OM))
    assert abs(clipped[1]) <= WMAX < abs(paper[1])


def test_an_infinite_rate_limit_is_the_paper_law_bit_for_bit():
    prev = 0.3
    for goal in ((1.0, 0.2), (-0.5, 0.7), (0.01, -0.02)):
        a = command(goal, (0.1, -0.1, 0.4), prev)
        b = tracking_command(goal[0], goal[1], 0.1, -0.1, 0.4, prev, VMAX, WMAX, EV, EW, OM,
                             TAU, math.inf)
        assert a == b
