"""The `ros2 run` / `ros2 pkg executables` fallback against the colcon install space."""
import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
ROS2 = ROOT / 'scripts' / 'ros2_fallback' / 'ros2'
INSTALL = ROOT / 'install' / 'formation_control'
#: The installed executables (none without install/: the module is skipped, not an error at
#: collection)
EXECUTABLES = (sorted(p.name for p in (INSTALL / 'lib' / 'formation_control').iterdir())
               if (INSTALL / 'lib' / 'formation_control').is_dir() else [])

pytestmark = [pytest.mark.untimed,      # CLIs: may share the machine
              pytest.mark.skipif(not INSTALL.is_dir(), reason='run scripts/setup.sh first')]


def ros2(*args, env_extra=None):
    env = dict(os.environ)
    env['AMENT_PREFIX_PATH'] = str(INSTALL)
    env.update(env_extra or {})
    return subprocess.run([str(ROS2), *args], capture_output=True, text=True, env=env,
                          timeout=120)


def test_install_layout_is_ament():
    assert (INSTALL / 'share/ament_index/resource_index/packages/formation_control').is_file()
    assert (INSTALL / 'share/formation_control/package.xml').is_file()
    configs = sorted(p.name for p in (INSTALL / 'share/formation_control/config').glob('*.yaml'))
    assert configs == sorted(p.name for p in (ROOT / 'config').glob('*.yaml'))
    assert 'example2_pentagon.yaml' in configs


def test_pkg_executables_lists_every_executable():
    out = ros2('pkg', 'executables', 'formation_control')
    assert out.returncode == 0
    assert out.stdout.split('\n')[:-1] == [f'formation_control {e}' for e in EXECUTABLES]
    assert {'virtual_leader', 'robot_sim', 'follower_controller', 'checker', 'recorder',
            'simulate', 'check_formation', 'analyze'} <= set(EXECUTABLES)


def test_run_real_executable():
    out = ros2('run', 'formation_control', 'check_formation',
               str(ROOT / 'config/example2_pentagon.yaml'))
    assert out.returncode == 0, out.stderr
    assert 'Result: PASS' in out.stdout


def test_run_missing_executable():
    out = ros2('run', 'formation_control', 'nosuch')
    assert out.returncode != 0
    assert "No executable found: 'nosuch'" in out.stderr


def test_run_missing_package():
    out = ros2('run', 'nosuch_pkg', 'x')
    assert out.returncode != 0
    assert "Package 'nosuch_pkg' not found" in out.stderr


def test_other_subcommand_not_available():
    out = ros2('bag', 'record')
    assert out.returncode != 0 and 'not available in this environment' in out.stderr
