"""Conditions (9), (13), (14), (38), (39), bounds (21), (22), (27), (28), per-slot check."""
import math

import pytest
from numpy.testing import assert_allclose

from formation_control.core.reference.feasibility import (check_scenario, condition_eta_v,
                                                          condition_formation_speed,
                                                          condition_omega_margin,
                                                          condition_speed_ratio, distance_bound,
                                                          heading_bound)


def test_conditions_hand_values_table1():
    c9 = condition_speed_ratio(0.52, 0.99, math.pi / 10)
    assert_allclose(c9.lhs, 0.52 * 0.9801 / (math.pi / 10)) and c9.holds
    c13 = condition_eta_v(10.0, 11.5, 0.1, 0.52)
    assert_allclose(c13.rhs, 2 * (11.5 - 0.2) / (3 * 0.52)) and c13.holds
    c14 = condition_omega_margin(7.9, 11.5, 0.1)
    assert_allclose(c14.rhs, 11.4) and c14.holds
    assert not condition_omega_margin(11.45, 11.5, 0.1).holds
    c39 = condition_formation_speed(4.0, 2.5, math.pi / 18, 0.52)
    assert_allclose(c39.lhs, math.pi / 18 * 2.6) and c39.holds


def test_distance_bound_eq20_to_22():
    v_sup = math.pi / 10
    mu, b, w_mu, t_d = distance_bound(0.52, v_sup, 10.0, 0.99, 0.01, math.sqrt(101))
    reach = 0.52 * 0.9801 - v_sup
    assert_allclose(mu, 1.01 * v_sup / (10 * reach))
    assert_allclose(b, math.sqrt(2.01 / 1.99) * mu)
    assert_allclose(w_mu, 0.01 * v_sup * reach / (0.52 * 0.9801 + v_sup) * mu)
    assert_allclose(t_d, (101 / 2 - b * b / 2) / w_mu)


def test_heading_bound_eq26_to_28():
    mu, b, u_mu, t_e = heading_bound(11.5, 7.9, 0.1, 10.0, 0.01, 0.4)
    assert_allclose(mu, 1.01 / 20 * math.log(3.7 / 3.5))
    assert_allclose(b, math.sqrt(2.01 / 1.99) * mu)
    assert_allclose(u_mu, (3.6 * math.tanh(10 * mu) - 0.1) * mu)
    assert_allclose(t_e, (0.08 - b * b / 2) / u_mu)


def test_bounds_fail_cleanly_when_premise_fails():
    assert distance_bound(0.3, 0.31, 10.0, 0.99, 0.01, 1.0)[1] == math.inf
    assert heading_bound(11.5, 11.45, 0.1, 10.0, 0.01, 0.1)[1] == math.inf


def test_example1_paper_bounds(example1):
    report = check_scenario(example1)
    b = report.bounds['leader']
    assert round(b.b_D, 3) == 0.163            # paper: b_D = 0.163 m
    assert round(b.b_e_theta, 4) == 0.0028     # paper: b_etheta = 2.8e-3 rad
    assert report.ok


def test_example2_all_conditions_pass(example2):
    report = check_scenario(example2)
    assert [c.equation for c in report.conditions] == ['(9)', '(13)', '(14)', '(38)', '(39)']
    assert report.ok
    assert_allclose(report.r_min, 10.0, rtol=1e-9)
    assert_allclose(report.v_traj_sup, math.pi / 10, rtol=1e-12)


def test_example3_fails_eq38_and_names_follower2(example3):
    report = check_scenario(example3)
    failed = [c.equation for c in report.conditions if not c.holds]
    assert failed == ['(38)']
    breaching = [s.name for s in report.slots if not s.ok]
    assert breaching == ['robot2']
    robot2 = report.slots[2]
    assert_allclose(robot2.angle, math.pi / 2)
    # four breaches a lap, where the leader's radius of curvature equals R_f = 4 m,
    # near the ends of the major axis (x = +-10)
    assert len(robot2.breaches) == 4
    assert len(report.curvature_crossings) == 4
    for breach, crossing in zip(robot2.breaches, report.curvature_crossings):
        assert abs(breach.leader_x) > 9.0
        assert abs(breach.t_peak - crossing.t) < 0.05
        assert breach.kind == 'angular_rate'


def test_report_to_dict_is_json_ready(example3):
    data = check_scenario(example3).to_dict()
    assert data['ok'] is False
    assert data['conditions'][3]['holds'] is False


@pytest.mark.parametrize('angle, expected', [(math.pi / 2, False), (-math.pi / 2, True)])
def test_slot_side_decides(example3, angle, expected):
    from dataclasses import replace

    from formation_control.core.config.scenario import Slot
    formation = replace(example3.formation, followers=('a',), slots=(Slot(4.0, angle),),
                        initial_poses=((0.0, 0.0, 0.0),))
    report = check_scenario(replace(example3, formation=formation))
    assert report.slots[1].ok is expected
