"""The goal planner (trajectory.type goals): through every goal, C2, at rest at the last one,
within the formation's limits, and the same numbers however it is evaluated."""
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from bag_helpers import run_in_process
from formation_control.core.config.errors import ParameterError
from formation_control.core.config.parser import read_params_file, scenario_from_parameters
from formation_control.core.reference.feasibility import check_scenario, plan_failures
from formation_control.core.reference.goals import GoalPath
from formation_control.core.reference.replanned import Replanned
from formation_control.core.reference.factory import make_trajectory


@pytest.fixture
def params(root):
    return dict(read_params_file(root / 'config/goals_pentagon.yaml'))


def _scenario(params, **changes):
    flat = dict(params)
    flat.update({f'trajectory.{k}': v for k, v in changes.items()})
    return scenario_from_parameters(flat)


def test_the_plan_passes_every_goal_and_rests_at_the_last(params):
    scenario = _scenario(params)
    plan = make_trajectory(scenario.trajectory)
    t = np.arange(0.0, plan.period + 5.0, 0.01)
    x, y = plan.position(t)
    for gx, gy in scenario.trajectory.goals:
        assert np.min(np.hypot(x - gx, y - gy)) < 2e-3       # the 0.01 s samples pass by it
    assert_allclose(plan.position(plan.period), scenario.trajectory.goals[-1], atol=1e-9)
    assert_allclose(plan.position(plan.period + 3.0), scenario.trajectory.goals[-1], atol=1e-9)
    assert_allclose(plan.velocity(plan.period + 1.0), (0.0, 0.0))
    assert_allclose(plan.position(0.0), scenario.leader_initial_pose[:2], atol=1e-12)


def test_the_plan_is_c2_within_its_limits(params):
    scenario = _scenario(params)
    plan = make_trajectory(scenario.trajectory)
    tau = 0.01
    t = np.arange(0.0, plan.period, tau)
    vx, vy = plan.velocity(t)
    ax, ay = plan.acceleration(t)
    speed = np.hypot(vx, vy)
    assert speed.max() <= 0.3 * (1 + 1e-3)
    # acceleration continuous: no step between samples bigger than a smooth curve's
    assert np.max(np.hypot(np.diff(ax), np.diff(ay))) < 0.01
    # |dv/dt| within the bound (a quarter of v_max per second)
    assert np.max(np.abs(np.diff(speed) / tau)) <= 0.25 * scenario.robot.v_max * 1.01
    # the position is the integral of the velocity
    x, y = plan.position(t)
    assert np.max(np.hypot(np.diff(x) / tau - (vx[1:] + vx[:-1]) / 2,
                           np.diff(y) / tau - (vy[1:] + vy[:-1]) / 2)) < 1e-4
    report = check_scenario(scenario)
    assert report.ok, [c for c in report.conditions if not c.holds]


def test_scalar_and_array_evaluation_are_the_same_bits(params):
    plan = make_trajectory(_scenario(params).trajectory)
    t = np.arange(0.0, plan.period + 1.0, 0.37)
    xs, ys = plan.position(t)
    for k in range(0, t.size, 17):
        x, y = plan.position(float(t[k]))
        assert (x, y) == (xs[k], ys[k])


def test_a_fast_ask_is_slowed_down_and_says_why(params):
    scenario = _scenario(params, speed=5.0)
    plan = make_trajectory(scenario.trajectory)
    assert any('top speed' in note and '(39)' in note for note in plan.notes), plan.notes
    assert check_scenario(scenario).ok


def test_a_goal_behind_turns_about(params):
    scenario = _scenario(params, goals=[-6.0, 0.0])
    plan = make_trajectory(scenario.trajectory)
    assert any('behind the leader' in note for note in plan.notes)
    assert plan.problem is None and check_scenario(scenario).ok


def test_a_turn_tighter_than_the_formation_is_refused_with_its_reason(params):
    scenario = _scenario(params, goals=[12.0, 0.0, 12.0, 3.0])
    plan = make_trajectory(scenario.trajectory)
    assert plan.problem is not None and '(38)' in plan.problem
    report = check_scenario(scenario)
    assert not report.ok and not next(c for c in report.conditions
                                      if c.equation == '(38)').holds


def test_no_goal_holds_the_start_pose(params):
    del params['trajectory.goals']
    scenario = scenario_from_parameters(params)
    plan = make_trajectory(scenario.trajectory)
    assert_allclose(plan.position(np.array([0.0, 5.0, 50.0])),
                    ([0.0] * 3, [0.0] * 3))
    assert float(plan.heading(3.0)) == scenario.leader_initial_pose[2]
    assert check_scenario(scenario).ok
    assert scenario.duration == 20.0


def test_a_replanned_reference_continues_position_heading_and_speed(params):
    scenario = _scenario(params)
    first = make_trajectory(scenario.trajectory)
    reference = Replanned(first)
    t = 30.0
    x, y, heading, speed, kappa = reference.state_at(t)
    assert speed > 0.1
    plan = GoalPath((x, y, heading), [(x + 8.0, y - 2.0)], 0.3, scenario.trajectory.plan,
                    speed, kappa)
    reference.replace_from(t, plan)
    assert plan_failures(scenario, plan) == ''
    before = np.array(first.position(t))
    assert_allclose(reference.position(t), before, atol=1e-12)
    assert_allclose(reference.velocity(t + 1e-6), first.velocity(t), rtol=1e-3)
    x2, y2, heading2, speed2, _ = reference.state_at(t + 1e-6)
    assert abs(speed2 - speed) < 1e-4 and abs(math.remainder(heading2 - heading, math.tau)) < 1e-4
    assert_allclose(reference.position(t + plan.period + 1.0), (x + 8.0, y - 2.0), atol=1e-9)


@pytest.mark.parametrize('goals, match', [
    ([1.0, 2.0, 3.0], 'flat list'),
    ([1.0, math.nan], 'trajectory.goals'),
    ('far', 'trajectory.goals'),
])
def test_bad_goal_lists_are_refused(params, goals, match):
    with pytest.raises(ParameterError, match=match):
        _scenario(params, goals=goals)


def test_check_formation_prints_the_plan(root):
    result = run_in_process('check_formation', root / 'config/goals_pentagon.yaml')
    assert result.returncode == 0, result.stdout
    assert '  plan: 3 goal(s), ' in result.stdout and 'at rest at the last goal' in result.stdout


def test_simulate_follows_the_goals(root, tmp_path):
    result = run_in_process('simulate', root / 'config/goals_pentagon.yaml', '--out', tmp_path)
    assert result.returncode == 0, result.stderr
    import csv
    rows = [r for r in csv.DictReader(open(tmp_path / 'trajectory.csv')) if r['robot'] == 'leader']
    last = rows[-1]
    assert math.hypot(float(last['x']) - 4.0, float(last['y']) - 14.0) < 0.05


def test_check_formation_json_carries_the_plan(root):
    import json
    result = run_in_process('check_formation', root / 'config/goals_pentagon.yaml', '--json')
    plan = json.loads(result.stdout)['plan']
    assert plan['goals'] == [[12.0, 0.0], [16.0, 10.0], [4.0, 14.0]]
    assert plan['problem'] is None and plan['duration'] > 100.0 and plan['length'] > 38.0
