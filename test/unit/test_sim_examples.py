"""Behaviour: the paper's three examples through the offline simulator, and the kernel against
the plain Python loop of the same maths."""
import numpy as np
import pytest
from numpy.testing import assert_allclose

from formation_control.core.simulation.simulator import (COLUMNS, simulate, simulate_batch,
                                                         simulate_reference)


@pytest.fixture(scope='module')
def run1(example1):
    return simulate(example1)


@pytest.fixture(scope='module')
def run3(example3):
    return simulate(example3)


def test_example1_speed_and_bound(run1):
    s = run1.summary()['leader']
    assert 0.510 < s['max_abs_v'] <= 0.52            # paper: max |v| ~ 0.515 m/s <= v_max
    assert s['max_abs_omega_cmd'] < 11.5
    D = run1.column('D')[:, 0]
    assert np.all(D[run1.t > 22.0] <= s['b_D'])       # paper: D <= b_D for t > 22 s
    assert D[run1.t < 5.0].max() > s['b_D']           # and not trivially from the start


def test_example2_no_violation(example2):
    summary = simulate(example2).summary()
    assert set(summary) == {'leader', 'robot1', 'robot2', 'robot3', 'robot4', 'robot5'}
    for name, s in summary.items():
        assert s['omega_violation_steps'] == 0, name
        assert s['max_abs_omega_cmd'] < 11.5
        assert s['max_abs_v'] <= 0.52 + 1e-12


def test_example3_only_follower2_breaches_early(run3):
    summary = run3.summary()
    breaching = [n for n, s in summary.items() if s['omega_violation_steps']]
    assert breaching == ['robot2']
    s = summary['robot2']
    assert s['first_omega_violation_time'] < 25.0      # paper: within the first 25 s
    assert s['omega_violation_episodes'] == 4          # four times a lap
    # the episodes themselves, as the checker reports them (the same type and keys)
    episodes = s['violations']
    assert len(episodes) == 4 and sum(e['steps'] for e in episodes) == s[
        'omega_violation_steps']
    assert episodes[0]['start'] == s['first_omega_violation_time']
    assert all(e['peak'] > 11.5 and e['end'] > e['start'] for e in episodes)
    w = run3.column('omega_cmd')[:, 2]
    x = run3.column('x')[:, 0]
    # every violation happens with the leader near an end of the major axis
    assert np.all(np.abs(x[np.abs(w) > 11.5]) > 9.0)


def test_kernel_equals_plain_loop(example2):
    fast = simulate(example2, duration=5.0).history
    slow = simulate_reference(example2, duration=5.0)
    assert fast.shape == slow.shape == (501, 6, len(COLUMNS))
    assert_allclose(fast, slow, rtol=0, atol=1e-12)


def test_batch_equals_single_runs(example2, example3):
    single = [simulate(sc, duration=3.0) for sc in (example2, example3)]
    batch = simulate_batch([example2, example3], duration=3.0)
    for a, b in zip(single, batch):
        assert a.names == b.names
        assert_allclose(a.history, b.history, rtol=0, atol=0)
        assert_allclose(a.stats, b.stats, rtol=0, atol=0)


def test_record_stride_and_stats_only(example2):
    every10 = simulate(example2, duration=2.0, record_every=10)
    full = simulate(example2, duration=2.0)
    assert every10.history.shape[0] == 21
    assert_allclose(every10.history, full.history[::10])
    none = simulate(example2, duration=2.0, record_every=0)
    assert none.history.shape[0] == 0
    assert_allclose(none.stats, full.stats)


def test_leader_starts_on_reference_singular_point(example2):
    run = simulate(example2, duration=0.05)
    assert run.column('v_cmd')[0, 0] == 0.0 and run.column('D')[0, 0] == 0.0
    assert run.column('D')[1, 0] > 1e-6


def test_a_large_formation_split_over_cores_is_the_same_bit_for_bit(tmp_path, monkeypatch):
    """Followers are independent given the leader: a scenario of 100 followers runs as one
    part per core, each with its own copy of the leader, and gives exactly the result of one
    part (the split forced to 2 parts here, whatever the machine's cores)."""
    import subprocess
    import sys
    from pathlib import Path
    import numba
    from formation_control.core.simulation import simulator as sim
    from formation_control.core.config.parser import load_scenario
    root = Path(__file__).resolve().parents[2]
    config = tmp_path / 'ring100.yaml'
    subprocess.run([sys.executable, str(root / 'scripts/ring_config.py'), '100', '--out',
                    str(config)], check=True, capture_output=True)
    scenario = load_scenario(config)
    assert sim.split_parts(100, 2) == [(0, 50), (50, 100)]
    assert sim.split_parts(40, 2) == [(0, 40)]
    assert len(sim.kernel_layout([scenario], 300, False, 2).spans) == 2   # two leader copies
    runs = []
    for cores in (1, 2):
        monkeypatch.setattr(numba, 'get_num_threads', lambda c=cores: c)
        runs.append(simulate(scenario, duration=3.0))
    one, split = runs
    assert split.names == one.names and len(one.names) == 101
    np.testing.assert_array_equal(split.history, one.history)
    np.testing.assert_array_equal(split.stats, one.stats)
    np.testing.assert_array_equal(split.bound_D, one.bound_D)
    assert split.summary() == one.summary()
