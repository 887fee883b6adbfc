"""Shared fixtures: repository paths and the example scenarios."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

from formation_control.core.config import load_scenario

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / 'config'


@pytest.fixture(scope='session')
def root() -> Path:
    return ROOT


@pytest.fixture(scope='session')
def example1():
    return load_scenario(CONFIG / 'example1_single.yaml')


@pytest.fixture(scope='session')
def example2():
    return load_scenario(CONFIG / 'example2_pentagon.yaml')


@pytest.fixture(scope='session')
def example3():
    return load_scenario(CONFIG / 'example3_square.yaml')


def pytest_configure(config):
    os.environ.setdefault('NUMBA_CACHE_DIR', str(ROOT / 'build' / 'numba-cache'))


_DOMAIN = iter(range((os.getpid() * 13) % 60 + 170, 10_000))


@pytest.fixture
def ros_env():
    """Environment for subprocesses: the sourced workspace (scripts/env.sh, which
    scripts/test.sh sources) on a DDS domain of the test's own."""
    import shutil
    if shutil.which('ros2') is None:
        pytest.skip('ros2 is not on PATH: run through scripts/test.sh (source scripts/env.sh)')
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(170 + (next(_DOMAIN) - 170) % 45)   # 170..214
    env['PYTHONUNBUFFERED'] = '1'
    return env
