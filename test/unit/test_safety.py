"""Collision avoidance: the barrier filter (core), its config keys, the offline simulator with it,
the separation report, and a lockstep run with it equal to the offline simulator."""
import math

import numpy as np
import pytest
from numba import njit
from numpy.testing import assert_allclose, assert_array_equal

from formation_control.core.config.parser import read_params_file, scenario_from_parameters
from formation_control.core.config.errors import ParameterError
from formation_control.core.control.kinematics import clamp_wheels, unicycle_step
from formation_control.core.control.neighbours import NeighbourPoses
from formation_control.core.control.safety import safety_filter, wire_heading
from formation_control.core.control.separation import SeparationMonitor, separation_report
from formation_control.core.simulation.simulator import simulate, simulate_reference

from conftest import CONFIG

CROSSING = CONFIG / 'crossing_safety.yaml'
R, L, GAMMA, RANGE, V_MAX, W_MAX, TAU = 0.08, 0.02, 5.0, 1.0, 0.52, 11.5, 0.01


def crossing(**changes):
    params = read_params_file(CROSSING)
    params.update({k.replace('__', '.'): v for k, v in changes.items()})
    return scenario_from_parameters(params)


def lookahead(x, y, theta):
    return np.array([x + L * math.cos(theta), y + L * math.sin(theta)])


def barrier_holds(v, omega, own, others):
    """The exact reciprocal condition of every neighbour in range, for command (v, omega)."""
    p = lookahead(*own)
    nx, ny, nth = unicycle_step(own[0], own[1], own[2], v, omega, TAU)
    step = lookahead(nx, ny, nth) - p
    for other in others:
        q = lookahead(*other[:3])
        dist = float(np.hypot(*(p - q)))
        if dist > RANGE:
            continue
        n = (p - q) / dist
        h = dist - 2 * (R + L) - other[3]
        if float(n @ step) < -0.5 * GAMMA * TAU * max(h, 0.0) - 1e-12:
            return False
    return True


def filt(v, omega, own, others):
    rows = np.array(others, dtype=float).reshape(-1, 4)
    return safety_filter(v, omega, own[0], own[1], own[2], rows, rows.shape[0], R, L, GAMMA,
                         RANGE, V_MAX, W_MAX, TAU)


def test_no_neighbour_in_range_passes_the_command_clipped_to_the_box():
    assert filt(0.3, -2.0, (0, 0, 0), []) == (0.3, -2.0, math.inf, 0)
    far = [(5.0, 0.0, math.pi, 0.0)]
    assert filt(0.3, -2.0, (0, 0, 0), far)[:2] == (0.3, -2.0)
    # the paper's controller can exceed w_max where (13) fails: the filter never passes that
    assert filt(0.9, 40.0, (0, 0, 0), far)[:2] == (V_MAX, W_MAX)


def test_head_on_neighbour_slows_the_robot_to_what_the_barrier_allows():
    own, other = (0.0, 0.0, 0.0), (0.27, 0.0, math.pi, 0.0)   # look-ahead gap 0.03 m
    v, omega, gap, cuts = filt(0.5, 0.0, own, [other])
    assert_allclose(gap, 0.27 - 2 * L - 2 * (R + L))
    assert cuts == 1 and 0.0 <= v < 0.5
    assert barrier_holds(v, omega, own, [other])
    # the robot backing away is not held back
    assert filt(-0.4, 0.0, own, [other])[:2] == (-0.4, 0.0)


def test_overlapping_pair_may_not_get_any_closer():
    own, other = (0.0, 0.0, 0.0), (0.1, 0.0, math.pi, 0.0)    # closer than 2 (r + l)
    v, omega, gap, _ = filt(0.5, 0.0, own, [other])
    assert gap < 0 and v <= 1e-12
    assert barrier_holds(v, omega, own, [other])


def test_random_scenes_keep_the_exact_barrier_and_the_box():
    rng = np.random.default_rng(12)
    changed = 0
    for _ in range(3000):
        own = (*rng.uniform(-0.3, 0.3, 2), rng.uniform(-math.pi, math.pi))
        count = int(rng.integers(1, 8))
        others = []
        while len(others) < count:
            cand = (*rng.uniform(-0.8, 0.8, 2), rng.uniform(-math.pi, math.pi),
                    float(rng.choice([0.0, 0.0, 0.01])))
            gap = float(np.hypot(*(lookahead(*own) - lookahead(*cand[:3])))) - 2 * (R + L)
            if gap - cand[3] >= 0.0:          # a scene the barrier has kept so far
                others.append(cand)
        v0, w0 = rng.uniform(-0.7, 0.7), rng.uniform(-15.0, 15.0)
        v, omega, _, _ = filt(v0, w0, own, others)
        assert abs(v) <= V_MAX and abs(omega) <= W_MAX
        _, _, _, _, saturated = clamp_wheels(v, omega, 0.02, 0.09, 52.0)
        assert not saturated                      # the wheel clamp (1) never binds
        assert barrier_holds(v, omega, own, others), (own, others, v0, w0, v, omega)
        box = (min(max(v0, -V_MAX), V_MAX), min(max(w0, -W_MAX), W_MAX))
        if barrier_holds(*box, own, others):
            assert (v, omega) == box              # nothing changed when nothing must
        else:
            changed += 1
    assert changed > 300                          # the scenes did exercise the filter


def test_compiled_filter_is_the_same_code_bit_for_bit():
    compiled = njit(safety_filter.py_func if hasattr(safety_filter, 'py_func')
                    else safety_filter)
    rng = np.random.default_rng(3)
    for _ in range(300):
        rows = np.column_stack([rng.uniform(-0.6, 0.6, (6, 2)), rng.uniform(-3, 3, 6),
                                np.zeros(6)])
        args = (rng.uniform(-0.6, 0.6), rng.uniform(-12, 12), 0.0, 0.0, rng.uniform(-3, 3),
                rows, 6, R, L, GAMMA, RANGE, V_MAX, W_MAX, TAU)
        assert safety_filter(*args) == compiled(*args)


def test_wire_heading_is_what_a_node_reads_from_the_quaternion():
    from formation_control.core.inputs.stamps import yaw_of
    for theta in np.linspace(-20.0, 20.0, 401):
        half = 0.5 * theta
        assert wire_heading(theta) == yaw_of(0.0, 0.0, math.sin(half), math.cos(half))


def test_safety_keys_default_from_the_robot_and_are_validated():
    sc = crossing(safety__enabled=False, safety__robot_radius=None)
    assert not sc.barrier.enabled
    assert_allclose(sc.barrier.robot_radius, 0.75 * 0.09)
    assert_allclose(sc.barrier.lookahead, 0.25 * sc.barrier.robot_radius)
    on = crossing()
    assert on.barrier.enabled and on.barrier.robot_radius == 0.08
    assert_allclose(on.barrier.separation, 0.16)
    for key, value, words in (('safety.gamma', 200.0, '1 / controller.sample_time'),
                              ('safety.sensing_range', 0.1, 'must be >='),
                              ('safety.enabled', 'yes', 'true or false'),
                              ('safety.robot_radius', -1.0, '>= 0.0001'),
                              ('safety.radius', 0.1, 'safety.robot_radius')):
        with pytest.raises(ParameterError) as err:
            crossing(**{key.replace('.', '__'): value})
        assert key in str(err.value) and words in str(err.value), str(err.value)


def test_crossing_paths_collide_without_the_filter_and_not_with_it():
    off, on = simulate(crossing(safety__enabled=False)), simulate(crossing())
    sep_off, sep_on = off.separation(), on.separation()
    assert sep_off.closest.minimum < 0.16 and sep_off.episodes >= 1
    assert sep_on.closest.minimum >= 0.16 and sep_on.episodes == 0
    print(sep_off.line(), '|', sep_on.line())
    s_on, s_off = on.summary(), off.summary()
    for name in on.names[1:]:
        assert s_on[name]['max_abs_omega_cmd'] <= W_MAX
        assert s_on[name]['max_abs_v'] <= V_MAX
        assert s_on[name]['wheel_saturation_steps'] == 0
        assert s_on[name]['omega_violation_steps'] == 0
        assert s_on[name]['safety_active_steps'] > 0 or name == 'robot5'
        assert abs(s_on[name]['final_D'] - s_off[name]['final_D']) < 0.3
    assert 'safety_active_steps' not in s_off['robot1']


def test_reference_loop_equals_the_kernel_with_the_filter():
    sc = crossing(duration=3.0)
    assert_allclose(simulate_reference(sc), simulate(sc).history, rtol=0, atol=1e-12)


def test_safety_keys_with_the_filter_off_change_nothing():
    plain = read_params_file(CROSSING)
    for key in [k for k in plain if k.startswith('safety.')]:
        del plain[key]
    base = simulate(scenario_from_parameters(plain))
    keyed = simulate(crossing(safety__enabled=False, safety__gamma=1.0))
    assert_array_equal(base.history, keyed.history)


def test_separation_report_finds_every_episode_and_the_monitor_agrees():
    t = np.arange(8) * 0.5
    x = np.array([[0, 1.0], [0, 0.5], [0, 0.1], [0, 0.12], [0, 0.5], [0, 0.1], [0, 1], [0, 2]])
    y = np.zeros_like(x)
    report = separation_report(t, x, y, ['a', 'b'], 0.2)
    (pair,) = report.pairs
    assert (pair.a, pair.b, pair.minimum, pair.time) == ('a', 'b', 0.1, 1.0)
    assert [(e.start, e.end, e.minimum) for e in pair.episodes] == [(1.0, 1.5, 0.1),
                                                                    (2.5, 2.5, 0.1)]
    monitor = SeparationMonitor(0.2, ('a', 'b'))
    for k in range(len(t)):
        monitor.sample(float(t[k]), {'a': (x[k, 0], 0.0), 'b': (x[k, 1], 0.0)})
    assert monitor.report() == report
    assert report.to_dict()['contact_episodes'] == 2


def test_neighbour_poses_wait_for_every_neighbour_of_a_step():
    poses = NeighbourPoses(['a', 'b'], speed=1.0, timeout=0.5)
    poses.offer_step('a', 3, (1.0, 2.0, 0.5), current=3)
    assert not poses.complete(3) and poses.waiting_for(3) == ('b',)
    poses.offer_step('b', 3, (4.0, 5.0, 0.1), current=3)
    poses.offer_step('b', 3, (9.0, 9.0, 9.0), current=3)        # a repeated tick: first wins
    poses.offer_step('a', 2, (0.0, 0.0, 0.0), current=3)        # a step already done: dropped
    rows, count = poses.at_step(3)
    assert count == 2
    assert_array_equal(rows[:2], [[1.0, 2.0, 0.5, 0.0], [4.0, 5.0, 0.1, 0.0]])
    # realtime: the newest pose, its age as a margin, a silent one left out
    poses.offer('a', 1_000_000_000, (1.0, 1.0, 0.0))
    poses.offer('b', 1_400_000_000, (2.0, 2.0, 0.0))
    rows, count = poses.newest(1_600_000_000)
    assert count == 1 and rows[0, 1] == 2.0
    assert_allclose(rows[0, 3], 0.2)


def test_check_formation_fails_slots_the_filter_cannot_hold(capsys):
    from formation_control.cli import check_formation
    assert check_formation.main([str(CROSSING)]) == 0
    assert 'PASS closest slots robot4 and robot5: 1.5 m' in capsys.readouterr().out
    assert check_formation.main([str(CROSSING), '-p', 'formation.radius:=0.15']) == 1
    out = capsys.readouterr().out
    assert 'FAIL slots of robot1 and robot2 are 0.15 m apart, closer than 0.2 m' in out
    assert 'FAIL: slot spacing (6 pair(s))' in out
    # with the filter off, touching bodies are a warning, not a failure
    assert check_formation.main([str(CROSSING), '-p', 'formation.radius:=0.15',
                                 '-p', 'safety.enabled:=false']) == 0
    assert 'WARN slots of robot1 and robot2 are 0.15 m apart, closer than 0.16 m' in \
        capsys.readouterr().out


def test_check_formation_warns_of_starts_closer_than_the_bodies(capsys):
    """Initial poses closer than 2 r: a WARN line per pair (and in --json), the exit code
    still that of the conditions."""
    import json
    from formation_control.cli import check_formation
    example2 = CROSSING.parent / 'example2_pentagon.yaml'
    assert check_formation.main([str(example2)]) == 0
    assert 'PASS closest starts robot1 and robot2: 2 m' in capsys.readouterr().out
    starts = '[2.0, 0.0, 1.0, 2.1, 0.0, -0.5, 0.0, 4.0, 0.0, 0.0, -4.0, -1.0, 2.0, 0.05, 0.0]'
    assert check_formation.main([str(example2), '-p', f'formation.initial_poses:={starts}']) == 0
    out = capsys.readouterr().out
    assert 'WARN robot1 and robot5 start 0.05 m apart, closer than 0.135 m' in out
    assert 'WARN robot2 and robot5 start 0.1118 m apart' in out
    assert 'WARN robot1 and robot2 start 0.1 m apart' in out
    assert 'Result: PASS' in out
    assert check_formation.main([str(example2), '--json',
                                 '-p', f'formation.initial_poses:={starts}']) == 0
    spacing = json.loads(capsys.readouterr().out)['initial_spacing']
    assert spacing['too_close_count'] == 3
    assert spacing['too_close'][0] == {'pair': ['robot1', 'robot5'], 'distance': 0.05}
    # --simulate: the closest approach of the simulated run as simulate prints it
    assert check_formation.main([str(example2), '--simulate', '1',
                                 '-p', f'formation.initial_poses:={starts}']) == 0
    assert ('  separation: closest robot1-robot5 0.029 m at t = 0.16 s; 3 contact episode(s)'
            ' below 2 r = 0.135 m') in \
        capsys.readouterr().out


def test_simulate_reports_contacts_and_refuses_an_unknown_override(tmp_path, capsys):
    import json
    from formation_control.cli import simulate as cli
    assert cli.main([str(CROSSING), '--out', str(tmp_path), '--duration', '5',
                     '-p', 'safety.enabled:=false']) == 0
    out = capsys.readouterr().out
    assert 'closest robot3-robot4 0.004 m at t = 1.62 s; 5 contact episode(s)' in out
    assert 'robot3 and robot4 closer than 2 r from t = 1.25 to 1.97 s' in out
    summary = json.loads((tmp_path / 'summary.json').read_text())
    assert summary['separation']['contact_episodes'] == 5
    assert summary['safety_enabled'] is False
    with pytest.raises(SystemExit) as exc:
        cli.main([str(CROSSING), '--out', str(tmp_path), '-p', 'safety.enabld:=false'])
    assert exc.value.code == 2
    assert 'did you mean safety.enabled?' in capsys.readouterr().err


def test_checker_line_names_the_contacts():
    from formation_control.presentation.checker_line import checker_line
    base = {'violating_robots': [], 'robots': {}}
    sep = {'minimum': 0.004, 'closest_pair': ['robot3', 'robot4'], 'time_of_minimum': 1.62,
           'contact_distance': 0.16, 'contact_episodes': 5}
    assert checker_line({**base, 'separation': sep}) == (
        'no w_max violation; 5 contact episode(s) below 2 r = 0.16 m (closest robot3-robot4 '
        '0.004 m at t = 1.62 s)')
    held = {**sep, 'minimum': 0.181, 'contact_episodes': 0}
    assert checker_line({**base, 'separation': held, 'safety_enabled': True}).endswith(
        'no contact (closest robot3-robot4 0.181 m at t = 1.62 s)')
    assert checker_line({**base, 'separation': held}) == 'no w_max violation'


def test_random_scenes_with_the_filter_never_touch():
    """Random formations and starts: with the filter no pair comes closer than 2 r and every
    command stays inside the box of (3)."""
    import random
    base = read_params_file(CROSSING)
    rng = random.Random(7)
    tried = 0
    while tried < 25:
        n = rng.randint(3, 8)
        radius = rng.uniform(0.6, 2.0)
        angles = sorted(rng.uniform(0, 2 * math.pi) for _ in range(n))
        if any(2 * radius * math.sin(abs(a - b) / 2) < 0.22
               for i, a in enumerate(angles) for b in angles[:i]):
            continue
        poses = []
        for _ in angles:
            b, d = rng.uniform(0, 2 * math.pi), rng.uniform(0.3, 2.5)
            poses += [10 + d * math.cos(b), d * math.sin(b), rng.uniform(-3, 3)]
        starts = [(poses[3 * i], poses[3 * i + 1]) for i in range(n)]
        if any(math.dist(p, q) < 0.25 for i, p in enumerate(starts) for q in starts[:i]):
            continue
        tried += 1
        params = {**base, 'formation.radius': radius, 'formation.angles': angles,
                  'formation.followers': [f'f{i}' for i in range(n)],
                  'formation.initial_poses': poses, 'duration': 20.0}
        result = simulate(scenario_from_parameters(params))
        assert result.separation().closest.minimum >= 0.16, (n, radius, angles, poses)
        assert np.abs(result.column('v_cmd')[:, 1:]).max() <= V_MAX
        assert np.abs(result.column('omega_cmd')[:, 1:]).max() <= W_MAX


def _pair_by_pair(monitor, t, name, other, positions, started, ended, hypot=math.hypot):
    """The reference of one pair: its distance, its minimum, and its episode looked at on
    every sample (update and sample inline it and look only when near or open). ``hypot``:
    numpy's for update (as separation_report), math's for sample."""
    here, there = positions[name], positions[other]
    key = monitor._key(name, other)
    d = float(hypot(here[0] - there[0], here[1] - there[1]))
    best = monitor.minimum.get(key)
    if best is None or d < best[0]:
        monitor.minimum[key] = (d, t)
    monitor._episode(t, key, d, started, ended)


@pytest.mark.parametrize('seed', range(5))
def test_the_monitors_fast_update_equals_the_pair_by_pair_one(seed):
    """update() takes a robot's every pair in one array operation and looks at an episode
    only when near or open; the same random walk of robots that meet, part and appear late
    gives the same minima, episodes and log pairs as the pair-by-pair path."""
    import random
    rng = random.Random(seed)
    names = tuple(f'r{i}' for i in range(6))
    fast, slow = SeparationMonitor(0.3, names), SeparationMonitor(0.3, names)
    positions = {}
    for k in range(3000):
        name = rng.choice(names[:3] if k < 500 else names)     # three robots appear late
        x, y = positions.get(name, (rng.uniform(-1, 1), rng.uniform(-1, 1)))
        positions[name] = (x + rng.uniform(-0.1, 0.1), y + rng.uniform(-0.1, 0.1))
        t = 0.01 * k
        got = fast.update(t, name, *positions[name])
        want = ([], [])
        for other in positions:
            if other != name:
                _pair_by_pair(slow, t, name, other, positions, *want, hypot=np.hypot)
        assert got == want
    assert fast.report() == slow.report()           # the minima folded in from the rows
    assert fast.minimum == slow.minimum and fast.episodes == slow.episodes
    assert sum(len(e) for e in fast.episodes.values()) > 10     # contacts were exercised


@pytest.mark.parametrize('seed', range(3))
def test_the_monitors_lockstep_sample_equals_the_pair_by_pair_one(seed):
    """sample() (every robot at one instant, lockstep) inlines the same way: the same minima,
    episodes and log pairs as every pair taken one by one, in the robots' order."""
    import random
    rng = random.Random(seed)
    names = tuple(f'r{i}' for i in range(6))
    fast, slow = SeparationMonitor(0.3, names), SeparationMonitor(0.3, names)
    positions = {name: (rng.uniform(-1, 1), rng.uniform(-1, 1)) for name in names}
    for k in range(2000):
        here = names if k >= 300 else names[:4]                  # two robots appear late
        positions = {n: (positions[n][0] + rng.uniform(-0.1, 0.1),
                         positions[n][1] + rng.uniform(-0.1, 0.1)) for n in names}
        at = {n: positions[n] for n in here}
        got = fast.sample(0.01 * k, at)
        want = ([], [])
        for i, name in enumerate(here):
            for other in here[i + 1:]:
                _pair_by_pair(slow, 0.01 * k, name, other, at, *want)
        assert got == want
    assert fast.minimum == slow.minimum and fast.episodes == slow.episodes
    assert sum(len(e) for e in fast.episodes.values()) > 10     # contacts were exercised


@pytest.mark.parametrize('order', [('a0', 'b0', 'a1', 'b1'), ('a0', 'a1', 'b0', 'b1')])
def test_the_realtime_monitor_compares_states_of_the_same_time(order):
    """A robot whose states reach the checker late is compared with the others' states of
    its time, not with where they are by then: b leaves the spot a reaches one second later,
    and they never meet (compared with newest positions, both orders read a contact)."""
    states = {'a0': (0.0, 0.0, 0.0), 'a1': (1.0, 1.0, 0.0),
              'b0': (0.0, 1.0, 0.0), 'b1': (1.0, 1.0, 5.0)}
    monitor = SeparationMonitor(0.2, ('a', 'b'), apart=0.03)
    said = [monitor.update(*states[key][:1], key[0], *states[key][1:]) for key in order]
    assert all(started == [] for started, _ in said)
    (pair,) = monitor.report().pairs
    assert (pair.minimum, pair.time, pair.episodes) == (1.0, 0.0, ())
    # an episode open goes on while the other's states are late: it ends with a sample
    monitor = SeparationMonitor(0.2, ('a', 'b'), apart=0.03)
    monitor.update(0.0, 'a', 0.0, 0.0)
    assert monitor.update(0.0, 'b', 0.1, 0.0)[0] == [('a', 'b', 0.1)]
    assert monitor.update(1.0, 'a', 5.0, 0.0) == ([], [])          # b's state of then: none
    started, ended = monitor.update(1.0, 'b', 0.1, 0.0)
    assert started == [] and [(a, b, e.start, e.end) for a, b, e in ended] == [
        ('a', 'b', 0.0, 0.0)]
