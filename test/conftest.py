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
