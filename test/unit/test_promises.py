"""The promises that hold: the clipped law keeps w_max by construction, Assumption 1 (5) at
t = 0, and the settle time re-armed from the last instant a robot was outside (5)."""
from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from formation_control.core.config.errors import ParameterError
from formation_control.core.config.parser import load_scenario, read_params_file
from formation_control.core.config.parser import scenario_from_parameters
from formation_control.core.reference.feasibility import check_scenario, distance_bound
from formation_control.core.reference.settle import outside_assumption_1, settle_time_from
from formation_control.core.simulation.simulator import (COLUMNS, STATS, simulate,
                                                         simulate_reference)

CONFIG = Path(__file__).resolve().parents[2] / 'config'
EX2 = CONFIG / 'example2_pentagon.yaml'
EX3 = CONFIG / 'example3_square.yaml'


def _with_law(path: Path, law: object) -> object:
    params = read_params_file(path)
    params['controller.theta_d_rate_limit'] = law
    return scenario_from_parameters(params)


def _comparison_time(d0: float, v_max: float, v_sup: float, eta_v: float, delta: float,
                     bound: float) -> float:
    """How long y' = -(v_max delta^2 eta_v y / (1 + eta_v y) - v_sup) takes from d0 to bound,
    integrated numerically (RK4, fine steps)."""
    def g(y: float) -> float:
        return v_max * delta ** 2 * eta_v * y / (1.0 + eta_v * y) - v_sup
    y, t, h = d0, 0.0, 1e-3
    while y > bound:
        k1 = -g(y)
        k2 = -g(y + 0.5 * h * k1)
        k3 = -g(y + 0.5 * h * k2)
        k4 = -g(y + h * k3)
        step = h * (k1 + 2 * k2 + 2 * k3 + k4) / 6.0
        if y + step <= bound:
            return t + h * (y - bound) / -step
        y, t = y + step, t + h
    return t


@pytest.mark.parametrize('d0,eta_v,v_sup', [(0.5, 10.0, 0.314), (3.0, 2.0, 0.2),
                                            (1.2, 16.0, 0.45)])
def test_settle_time_is_the_comparison_systems_and_never_longer_than_22(d0, eta_v, v_sup):
    v_max, delta, zeta = 0.52, 0.99, 0.01
    _, bound, _, t22 = distance_bound(v_max, v_sup, eta_v, delta, zeta, d0)
    exact = settle_time_from(d0, v_max, v_sup, eta_v, delta, bound)
    assert_allclose(exact, _comparison_time(d0, v_max, v_sup, eta_v, delta, bound), rtol=1e-4)
    assert 0.0 < exact < t22


def test_settle_time_edges():
    assert settle_time_from(0.1, 0.52, 0.3, 10.0, 0.99, 0.2) == 0.0        # within b_D
    assert settle_time_from(1.0, 0.52, 0.6, 10.0, 0.99, 0.2) == math.inf   # (9) fails
    assert settle_time_from(1.0, 0.52, 0.0, 10.0, 0.99, 0.0) == math.inf   # b_D = y* = 0
    assert outside_assumption_1(0.2, 0.99) and not outside_assumption_1(0.1, 0.99)
    assert outside_assumption_1(math.pi, 0.99)                  # backwards is outside


@pytest.mark.parametrize('given,law', [('on', 'on'), (True, 'on'), ('off', 'off'),
                                       (False, 'off'), ('auto', 'auto'), (None, 'auto'),
                                       ('ON', 'on')])
def test_the_law_key_reads_yaml_booleans(given, law):
    params = read_params_file(EX2)
    params['controller.theta_d_rate_limit'] = given
    controller = scenario_from_parameters(params).controller
    assert controller.theta_d_rate_limit == law
    assert controller.clips_theta_d_hat() == (law == 'on')
    assert controller.clips_theta_d_hat(by_default=True) == (law != 'off')


@pytest.mark.parametrize('bad', ['yes please', 1, 2.5, ['on']])
def test_a_bad_law_is_refused_naming_the_key(bad):
    params = read_params_file(EX2)
    params['controller.theta_d_rate_limit'] = bad
    with pytest.raises(ParameterError, match='controller.theta_d_rate_limit'):
        scenario_from_parameters(params)


def test_example3_with_the_clip_never_exceeds_w_max_and_moves_little():
    """The paper's law breaks w_max at the cusps of Example 3 (Fig. 12); the clip keeps it by
    construction, and moves the robots by a fraction of a millimetre."""
    paper = simulate(load_scenario(EX3), duration=25.0)
    clipped_scenario = _with_law(EX3, 'on')
    clipped = simulate(clipped_scenario, duration=25.0)
    omega = COLUMNS.index('omega_cmd')
    assert np.abs(paper.history[:-1, :, omega]).max() > 100.0
    assert np.abs(clipped.history[:, :, omega]).max() <= clipped_scenario.robot.omega_max
    assert clipped.applied_count('omega_violation_steps') == 0
    assert paper.applied_count('omega_violation_steps') > 0
    moved = np.hypot(*(clipped.history[:, :, i] - paper.history[:, :, i] for i in (0, 1)))
    assert 1e-9 < moved.max() < 1e-3


def test_the_clip_is_the_same_in_the_kernel_and_the_plain_loop():
    scenario = _with_law(EX3, 'on')
    assert_allclose(simulate(scenario, duration=22.0).history,
                    simulate_reference(scenario, duration=22.0), rtol=0, atol=1e-12)


def test_example2_is_unchanged_by_the_clip():
    """Nowhere in Example 2 does theta_d_hat reach Omega_max: the clip changes no bit."""
    paper = simulate(load_scenario(EX2), duration=30.0)
    clipped = simulate(_with_law(EX2, 'on'), duration=30.0)
    assert np.array_equal(paper.history, clipped.history)


def test_assumption_1_at_t0_and_the_leader_starts_on_its_tangent():
    report = check_scenario(load_scenario(EX2))
    leader = report.bounds['leader']
    assert leader.D0 == 0.0
    assert_allclose(leader.e_theta0, math.pi / 2 - 1.57, rtol=1e-9)   # x_d's tangent
    assert leader.inside_assumption_1
    inside = {name: b.inside_assumption_1 for name, b in report.bounds.items()}
    assert inside == {'leader': True, 'robot1': False, 'robot2': False, 'robot3': False,
                      'robot4': False, 'robot5': True}
    assert_allclose(report.bounds['robot4'].cos_e_theta0, 0.3531, atol=1e-4)


def test_the_rearmed_promise_holds_where_22_is_never_reached():
    """Example 2: (22) gives 2e5-5e5 s; the re-armed settle time comes within 90 s, from the
    last instant each robot was outside (5), and D stays within b_D from then on."""
    scenario = load_scenario(EX2)
    result = simulate(scenario, duration=100.0)
    report = check_scenario(scenario)
    D = result.column('D')
    for i, name in enumerate(result.names):
        settle, held = result.rearmed(i)
        assert held == 'yes', name
        assert settle < 100.0 < report.bounds[name].T_D or name == 'leader'
        k = int(math.ceil(settle / 0.01 - 1e-9))
        assert D[k:, i].max() <= result.bound_D[i]
        stats = result.stats_of(i)
        last_out = stats['last_step_outside_5']
        if last_out >= 0:                                 # re-armed from there
            e = result.column('e_theta')[int(last_out), i]
            assert math.cos(e) < 0.99
            assert (np.cos(result.column('e_theta')[int(last_out) + 1:, i]) >= 0.99).all()
    summary = result.summary()['robot2']
    assert summary['D_rearmed_held'] == 'yes' and summary['last_outside_5'] == 0.03


def test_a_rearmed_promise_past_the_run_is_not_decided():
    result = simulate(load_scenario(EX2), duration=10.0)
    settle, held = result.rearmed(1)
    assert held == '' and settle > 10.0
    assert result.summary()['robot1']['D_rearmed_held'] is None


def test_the_leaders_heading_promise_is_armed_at_its_first_step():
    """The leader starts on x_d (D = 0: no direction): its e_theta promise counts from the
    step its goal leaves it, not from t = 0."""
    result = simulate(load_scenario(EX2), duration=5.0)
    assert result.stats_of(0)['e_theta_armed_step'] >= 1
    assert STATS.index('e_theta_armed_step') >= 0


def test_the_law_is_in_the_scenario_not_in_the_examples():
    for path in sorted(CONFIG.glob('example*.yaml')):
        assert load_scenario(path).controller.theta_d_rate_limit == 'auto'
        assert not load_scenario(path).controller.clips_theta_d_hat()
    assert replace(load_scenario(EX2).controller, theta_d_rate_limit='on').clips_theta_d_hat()


def test_a_live_promise_rearms_outside_5_and_forgets_what_broke_it_before():
    from formation_control.core.reference.settle import RearmedPromise
    promise = RearmedPromise(0.2, 0.52, 0.3, 10.0, 0.99)
    assert not promise.offer(0.0, 0.1, 1.0)          # armed at t = 0 within b_D
    assert promise.held == 'yes' and promise.armed_at == 0.0
    assert promise.offer(1.0, 0.3, 1.0)              # broken: D above b_D after T_D_rearmed
    assert not promise.offer(1.1, 0.4, 1.0)          # the first break only is news
    assert promise.held == 'no' and promise.broken_at == 1.0
    assert not promise.offer(2.0, 0.5, 0.0)          # outside (5): re-armed at 2 + T(0.5)
    assert promise.last_outside == 2.0 and promise.held == ''
    assert_allclose(promise.armed_at, 2.0 + settle_time_from(0.5, 0.52, 0.3, 10.0, 0.99, 0.2))
    assert not promise.offer(promise.armed_at + 0.1, 0.19, 1.0)
    assert promise.held == 'yes' and promise.to_dict()['armings'] == 2
