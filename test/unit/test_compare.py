"""compare_runs: a run's formation error D against a baseline run after settling."""
import math
from types import SimpleNamespace

import numpy as np
import pytest
from numpy.testing import assert_allclose

from formation_control.analysis.compare import compare_runs, settle_time
from formation_control.analysis.metrics import Analysis, RobotMetrics


def _metrics(name, t, D, b_D=0.1):
    return RobotMetrics(name=name, samples=t.size, commands=t.size, duration=float(t[-1] - t[0]),
                        max_abs_v=0.0, max_abs_v_cmd=0.0, max_abs_omega_cmd=0.0, omega_max=1.0,
                        omega_violation_steps=0, violation_step_indices=[], violations=[],
                        wheel_saturation_steps=0, b_D=b_D, D=D, D_t=t)


def _analysis(t0, robots, offline_D=None):
    t = np.arange(0.0, 20.0, 0.01)
    offline = None
    if offline_D is not None:
        history = np.zeros((t.size, 1, 8))
        history[:, 0, 7] = offline_D(t)
        offline = SimpleNamespace(names=['robot1'], t=t, history=history,
                                  bound_D=np.array([0.1]))
    return Analysis(bag=SimpleNamespace(path='bag'), scenario=None, tau=0.01, t0=t0,
                    robots=robots, offline=offline)


def test_runs_aligned_on_their_own_t0_and_compared_after_settling():
    t = np.arange(0.0, 20.0, 0.01)
    decay = lambda s: 3.0 * np.exp(-s / 2.0)          # noqa: E731 enters 0.1 at 6.80 s
    base = _analysis(100.0, {'robot1': _metrics('robot1', 100.0 + t, decay(t))}, decay)
    # the same run started 37.5 s later on the wall clock, 0.05 m further out after t = 10 s
    shifted = decay(t) + np.where(t > 10.0, 0.05, 0.0)
    run = _analysis(137.5, {'robot1': _metrics('robot1', 137.5 + t, shifted)}, decay)
    assert_allclose(settle_time(base, 'robot1'), 2.0 * math.log(30.0), atol=0.01)
    result = compare_runs(run, base, factor=2.0)
    r = result.robots['robot1']
    assert_allclose(r.max_abs_D_difference, 0.05, atol=1e-9)
    assert r.within and result.within and r.limit == pytest.approx(0.2)
    assert r.samples == np.sum(t >= r.settle_time)
    # a tighter band fails; so does a run that drifts away
    assert not compare_runs(run, base, factor=0.4).within
    drift = _analysis(137.5, {'robot1': _metrics('robot1', 137.5 + t, decay(t) + 0.02 * t)},
                      decay)
    assert not compare_runs(drift, base).within
    assert result.to_dict()['robots']['robot1']['within'] is True


def test_no_samples_after_settling_is_not_within():
    t = np.arange(0.0, 5.0, 0.01)
    D = np.full(t.size, 1.0)
    base = _analysis(0.0, {'robot1': _metrics('robot1', t, D)}, lambda s: 1.0 + 0 * s)
    run = _analysis(0.0, {'robot1': _metrics('robot1', t, D)}, lambda s: 1.0 + 0 * s)
    result = compare_runs(run, base)          # the offline D never enters b_D: never settles
    assert not result.within and result.robots['robot1'].samples == 0
    assert result.to_dict()['robots']['robot1']['settle_time'] is None   # inf -> null in JSON
    assert compare_runs(run, base, settle=1.0).robots['robot1'].max_abs_D_difference == 0.0
    with pytest.raises(ValueError):
        compare_runs(run, base, factor=0.0)
