"""Shared fixtures: repository paths, the example scenarios, the ROS contexts and the shared
lockstep runs; the test tiers.

Tiers, one folder each, each test marked with its folder's name:

- ``unit``: no ROS graph (core maths, the offline tools, bags, CLIs in-process): seconds;
- ``ros``: nodes spun in this process on a private context (and a few started with ros2 run);
- ``system``: the scripts and multi-process runs (run_formation.sh, network namespaces).

``scripts/test.sh --unit`` runs the first, ``scripts/test.sh`` all three.
"""
from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

from domains import domain_cycle
from formation_control.core.config.parser import load_scenario

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / 'config'


@pytest.fixture(scope='session')
def root() -> Path:
    return ROOT


@pytest.fixture
def ctx():
    """A private rclpy context on a DDS domain of the test's own."""
    import rclpy
    from ros_helpers import new_context
    context = new_context()
    yield context
    rclpy.shutdown(context=context)


@pytest.fixture
def config(root):
    """Example 2 (the pentagon)."""
    return root / 'config/example2_pentagon.yaml'


@pytest.fixture(scope='session')
def example1():
    return load_scenario(CONFIG / 'example1_single.yaml')


@pytest.fixture(scope='session')
def example2():
    return load_scenario(CONFIG / 'example2_pentagon.yaml')


@pytest.fixture(scope='session')
def example3():
    return load_scenario(CONFIG / 'example3_square.yaml')


TIERS = {
    'unit': 'no ROS graph: core maths, offline tools, bags, CLIs in-process',
    'ros': 'nodes in this process on a private rclpy context',
    'system': 'scripts and multi-process runs',
}


def pytest_addoption(parser):
    parser.addoption('--batch', choices=('all', 'untimed', 'timed'), default='all',
                     help="untimed: the unit tier and the tests marked untimed (they may share "
                     "the machine: scripts/test.sh runs them on three workers); timed: only "
                     "the others (wall-clock rates, deadlines and timeouts: one at a time); "
                     "all (default)")


def pytest_configure(config):
    os.environ.setdefault('NUMBA_CACHE_DIR', str(ROOT / 'build' / 'numba-cache'))
    for tier, what in TIERS.items():
        config.addinivalue_line('markers', f'{tier}: {what}')
    config.addinivalue_line('markers', 'untimed: a ros or system test whose result does not '
                            'depend on wall-clock timing (lockstep, refusals, CLIs): it may run '
                            'beside another test')


def pytest_collection_modifyitems(config, items):
    """Mark every test with its tier (its folder); a test outside the tiers is an error."""
    stray = []
    for item in items:
        tier = Path(str(item.fspath)).resolve().relative_to(ROOT / 'test').parts[0]
        if tier not in TIERS:
            stray.append(item.nodeid)
            continue
        item.add_marker(getattr(pytest.mark, tier))
    if stray:
        raise pytest.UsageError(f'tests outside test/unit, test/ros, test/system: {stray}')
    batch = config.getoption('--batch')
    if batch != 'all':
        keep, drop = [], []
        for item in items:
            # a unit test needs no ROS graph and no wall clock: untimed by its tier
            untimed = (item.get_closest_marker('untimed') is not None
                       or item.get_closest_marker('unit') is not None)
            (keep if untimed == (batch == 'untimed') else drop).append(item)
        config.hook.pytest_deselected(items=drop)
        items[:] = keep


_DOMAIN = domain_cycle(170, 204, os.getpid() * 13)


@pytest.fixture
def ros_env():
    """Environment for subprocesses: the sourced workspace (scripts/env.sh, which
    scripts/test.sh sources) on a DDS domain of the test's own."""
    import shutil
    if shutil.which('ros2') is None:
        pytest.skip('ros2 is not on PATH: run through scripts/test.sh (source scripts/env.sh)')
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(next(_DOMAIN))
    env['PYTHONUNBUFFERED'] = '1'
    return env


# --- whole-system lockstep runs, shared by the modules that read their bags -----------------
SCRIPT = ROOT / 'scripts' / 'run_formation.sh'
EX2 = CONFIG / 'example2_pentagon.yaml'
EX3 = CONFIG / 'example3_square.yaml'
LOCKSTEP_SECONDS = 22.0


def run_script(env, config, out, *extra, timeout=600):
    return subprocess.run([str(SCRIPT), str(config), '--out', str(out), *extra], env=env,
                          capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope='session')
def domain_env():
    import shutil
    if shutil.which('ros2') is None:
        pytest.skip('ros2 is not on PATH: run through scripts/test.sh')
    base = dict(os.environ)
    domains = domain_cycle(140, 169, os.getpid())

    def make():
        env = dict(base)
        env['ROS_DOMAIN_ID'] = str(next(domains))
        return env
    return make


def lockstep_runs(domain_env, tmp_path_factory, configs):
    """{name: (process, run directory, env)} of LOCKSTEP_SECONDS lockstep runs of ``configs``
    ({name: (config, extra arguments)}), all at once, each on its own domain: lockstep results
    do not depend on timing, so runs that share the machine still equal the offline
    simulator."""
    started = {}
    for name, (config, extra) in configs.items():
        out = tmp_path_factory.mktemp(name) / 'run'
        env = domain_env()
        started[name] = (subprocess.Popen(
            [str(SCRIPT), str(config), '--out', str(out), '--lockstep', '--duration',
             str(LOCKSTEP_SECONDS), *extra], env=env, stdout=subprocess.PIPE,
            stderr=subprocess.PIPE, text=True), out, env)
    runs = {}
    for name, (proc, out, env) in started.items():
        stdout, stderr = proc.communicate(timeout=600)
        runs[name] = (subprocess.CompletedProcess(proc.args, proc.returncode, stdout, stderr),
                      out, env)
    return runs


@pytest.fixture(scope='session')
def example_runs(domain_env, tmp_path_factory):
    """The lockstep runs of Examples 2 and 3, started together: Example 3 one process per node
    (the default), Example 2 in one process (the other layout; a third of the CPU; nobody reads
    its report: its run is not analysed, the tests analyse its bag themselves)."""
    return lockstep_runs(domain_env, tmp_path_factory,
                         {'ex2': (EX2, ['--no-analyze', '--single-process']), 'ex3': (EX3, [])})


@pytest.fixture(scope='session')
def ex3_run(example_runs):
    return example_runs['ex3']


@pytest.fixture(scope='session')
def ex2_run(example_runs):
    return example_runs['ex2']
