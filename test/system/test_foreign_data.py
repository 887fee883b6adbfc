"""A foreign node's garbage in a recorded run: the nodes refuse it, the recorder records it, and
the analysis leaves it out and says so; the run ends ok (issue 22)."""
import json
import math
import os
import shutil
import subprocess
import time
from pathlib import Path

import pytest
import rclpy
from nav_msgs.msg import Odometry

from domains import domain_cycle

pytestmark = pytest.mark.untimed   # lockstep, refusals, CLIs: may share the machine

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / 'scripts' / 'run_formation.sh'
EX2 = ROOT / 'config' / 'example2_pentagon.yaml'


def test_a_foreign_nan_odometry_is_ignored_and_the_run_ends_ok(tmp_path):
    if shutil.which('ros2') is None:
        pytest.skip('ros2 is not on PATH: run through scripts/test.sh')
    domain = next(domain_cycle(205, 214, os.getpid()))
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    out = tmp_path / 'run'
    proc = subprocess.Popen([str(SCRIPT), str(EX2), '--lockstep', '--duration', '4',
                             '--single-process', '--no-plots', '--out', str(out)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    node = rclpy.create_node('foreign', context=context)
    publisher = node.create_publisher(Odometry, '/robot1/odom', 10)
    try:
        deadline = time.monotonic() + 120
        while not (out / 'logs' / 'leader_started.json').exists():
            assert time.monotonic() < deadline and proc.poll() is None
            time.sleep(0.1)
        msg = Odometry()
        msg.header.stamp.sec = 1
        msg.pose.pose.position.x = math.nan
        msg.pose.pose.orientation.w = 1.0
        for _ in range(10):
            publisher.publish(msg)
            time.sleep(0.05)
        output, _ = proc.communicate(timeout=300)
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)
    assert proc.returncode == 0, output
    assert output.strip().splitlines()[-1].startswith('run_formation: ok (exit 0)')
    summary = json.loads((out / 'report' / 'summary.json').read_text())
    ignored = summary['ignored_messages']['/robot1/odom']
    assert ignored.get('not finite', 0) >= 1, ignored
    report = (out / 'report' / 'report.md').read_text()
    assert 'recorded messages ignored, as the nodes would refuse them' in report
    assert summary['violating_robots'] == []
