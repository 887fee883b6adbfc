"""A leader that is a robot (trajectory.type external): the config, the checks on its envelope,
the tools that need x_d refusing it, and the live watch against the envelope."""
import math

import pytest
from numpy.testing import assert_allclose

from bag_helpers import run_in_process
from formation_control.core.config.errors import ParameterError
from formation_control.core.config.parser import load_scenario, read_params_file
from formation_control.core.config.parser import scenario_from_parameters
from formation_control.core.reference.envelope import EnvelopeWatch, heading_rate, slot_speed
from formation_control.core.reference.feasibility import check_scenario


@pytest.fixture
def external(root):
    return root / 'config/external_leader.yaml'


def test_check_formation_passes_the_envelope_with_38_and_39_printed(external):
    result = run_in_process('check_formation', external)
    assert result.returncode == 0, result.stdout
    assert 'PASS (38)  R_f = 0.5 < R_des^min = 1.5' in result.stdout
    assert 'PASS (39)' in result.stdout and 'Result: PASS' in result.stdout
    assert 'max_speed = 0.08 m/s, R_des^min = min_turn_radius = 1.5 m' in result.stdout


def test_a_turn_tighter_than_the_formation_fails_38(external):
    result = run_in_process('check_formation', external, '-p',
                            'trajectory.min_turn_radius:=0.3')
    assert result.returncode == 1
    assert 'FAIL (38)  R_f = 0.5 < R_des^min = 0.3' in result.stdout
    assert 'Result: FAIL: (38)' in result.stdout


def test_the_envelope_is_the_worst_steady_turn_of_a_sampled_circle(external):
    """A circle of radius min_turn_radius ridden at max_speed (counter-clockwise: tb2, on the
    right, is the outer slot) gives the sampled check the envelope's numbers."""
    params = dict(read_params_file(external))
    scenario = scenario_from_parameters(params)
    v, rho = 0.08, 1.5
    params.update({'trajectory.type': 'circle', 'trajectory.radius': rho,
                   'trajectory.period': 2 * math.pi * rho / v, 'trajectory.center': [0.0, 0.0]})
    sampled = check_scenario(scenario_from_parameters(params))
    enveloped = check_scenario(scenario)
    outer = scenario.formation.slots[1]
    assert_allclose(sampled.slots[2].max_speed, slot_speed(v, rho, outer), rtol=1e-6)
    assert_allclose(enveloped.slots[2].max_speed, slot_speed(v, rho, outer))
    assert_allclose(sampled.slots[2].max_rate, heading_rate(v, rho), rtol=1e-3)
    assert_allclose(enveloped.v_traj_sup, v) and enveloped.r_min == rho
    assert_allclose(enveloped.bounds['tb1'].b_D, 0.3345, atol=1e-4)


def test_an_external_trajectory_needs_its_envelope(external):
    params = dict(read_params_file(external))
    del params['trajectory.min_turn_radius']
    with pytest.raises(ParameterError, match='trajectory.min_turn_radius'):
        scenario_from_parameters(params)
    params['trajectory.min_turn_radius'] = -1.0
    with pytest.raises(ParameterError, match='trajectory.min_turn_radius'):
        scenario_from_parameters(params)


def test_tools_that_need_x_d_refuse_an_external_leader_in_one_line(external, tmp_path):
    for tool, args in (('simulate', ('--out', tmp_path)), ('check_formation', ('--simulate',))):
        result = run_in_process(tool, external, *args)
        assert result.returncode == 2
        lines = result.stderr.strip().splitlines()
        assert len(lines) == 1 and 'has no reference x_d' in lines[0], result.stderr
    assert load_scenario(external).duration == 90.0


def _drive(watch, motion, seconds, tau=0.05):
    x = y = yaw = 0.0
    lines = []
    for k in range(int(seconds / tau)):
        t = k * tau
        line = watch.offer(t, x, y, yaw)
        if line:
            lines.append(line)
        v, omega = motion(t)
        x, y, yaw = x + v * math.cos(yaw) * tau, y + v * math.sin(yaw) * tau, yaw + omega * tau
    return lines


def test_the_watch_sees_a_leader_within_its_envelope_as_within():
    watch = EnvelopeWatch(0.08, 1.5)
    assert _drive(watch, lambda t: (0.08, 0.08 / 1.6 if t > 5 else 0.0), 20.0) == []
    assert_allclose(watch.max_seen_speed, 0.08, rtol=1e-3)
    assert watch.min_seen_radius > 1.5 and watch.summary()['episodes'] == []


def test_the_watch_reports_each_episode_outside_once_with_its_end():
    watch = EnvelopeWatch(0.08, 1.5)
    lines = _drive(watch, lambda t: (0.2, 0.0) if 5 <= t < 8 else
                   (0.05, 0.05 / 0.5) if 12 <= t < 14 else (0.05, 0.0), 20.0)
    assert len(lines) == 4, lines
    assert lines[0].startswith('leader outside its envelope at t = 5.') and 'speed' in lines[0]
    assert lines[1].startswith('leader back within its envelope at t = 8.')
    assert 'turn radius' in lines[2] and lines[3].startswith('leader back')
    first, second = watch.summary()['episodes']
    assert_allclose(first['max_speed'], 0.2, rtol=1e-6)
    assert second['min_radius'] == pytest.approx(0.5, rel=0.05)


def test_a_leader_turning_on_the_spot_is_within_its_envelope():
    watch = EnvelopeWatch(0.08, 1.5)
    assert _drive(watch, lambda t: (0.0, 0.5), 5.0) == []
