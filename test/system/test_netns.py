"""Hosts apart: scripts/netns_formation.sh puts the ground station (leader, checker, recorder)
and two robot computers (the followers) in network namespaces of their own, joined by veth to a
bridge, DDS over UDPv4 only, and drops 10 % of every namespace's incoming packets with iptables.
The formation error after settling must stay within 2 b_D of the same run without loss, and the
checker and the recorder must see every robot. Needs root, iproute2 and iptables (scripts/test.sh
installs iptables from Debian's packages when it can); skips with the reason otherwise."""
import json
import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / 'scripts' / 'netns_formation.sh'
EX2 = ROOT / 'config' / 'example2_pentagon.yaml'
#: Example 2 with every follower 0.6 m behind its slot, heading as the leader: offline, every
#: robot is within b_D by t = 5.2 s and none exceeds w_max (Example 2's own starts take until
#: 47.1 s, and two realtime runs of 60 s each were a quarter of the whole suite's time): 8 s
#: leave nearly 3 s settled to compare (about 280 samples a robot)
BEHIND = 0.6
DURATION = 8


def _near_slots_config(path: Path) -> Path:
    """Example 2 with the followers starting BEHIND m behind their slots."""
    import math
    import yaml
    from formation_control.core.config.parser import (read_params_file, ros_params_document,
                                                      scenario_from_parameters)
    from formation_control.core.control.slots import slot_goal
    params = read_params_file(EX2)
    del params['formation.initial_poses']
    scenario = scenario_from_parameters(params)
    lx, ly, lth = scenario.leader_initial_pose
    poses = []
    for slot in scenario.formation.slots:
        gx, gy = slot_goal(lx, ly, lth, slot.radius, slot.angle)
        poses += [gx - BEHIND * math.cos(lth), gy - BEHIND * math.sin(lth), lth]
    params['formation.initial_poses'] = poses
    path.write_text(yaml.safe_dump(ros_params_document(params), sort_keys=False))
    return path


def _why_not():
    if os.geteuid() != 0:
        return 'network namespaces need root'
    if shutil.which('ip') is None:
        return 'iproute2 (ip) is not installed'
    if shutil.which('iptables') is None:
        return 'iptables is not installed (Debian package iptables)'
    if shutil.which('ros2') is None:
        return 'ros2 is not on PATH: run through scripts/test.sh'
    return None


def _namespaces():
    out = subprocess.run(['ip', 'netns', 'list'], capture_output=True, text=True).stdout
    return {line.split()[0] for line in out.splitlines() if line.strip()}


@pytest.fixture(scope='module')
def netns_run(tmp_path_factory):
    reason = _why_not()
    if reason:
        pytest.skip(reason)
    folder = tmp_path_factory.mktemp('netns')
    out = folder / 'run'
    config = _near_slots_config(folder / 'example2_near_slots.yaml')
    env = dict(os.environ, ROS_DOMAIN_ID='231')
    before = _namespaces()
    proc = subprocess.run([str(SCRIPT), str(config), '--hosts', '2', '--loss', '0.1',
                           '--duration', str(DURATION), '--out', str(out), '--no-plots'],
                          env=env, capture_output=True, text=True, timeout=600)
    return proc, out, before


def test_formation_across_namespaces_with_10_percent_loss_stays_within_2_b_D(netns_run):
    proc, out, _ = netns_run
    assert proc.returncode == 0, proc.stdout + proc.stderr
    summary = json.loads((out / 'loss0.1' / 'report' / 'summary.json').read_text())
    comparison = summary['comparison']
    assert comparison['within'] and comparison['factor'] == 2.0
    followers = ['robot1', 'robot2', 'robot3', 'robot4', 'robot5']
    assert sorted(comparison['robots']) == followers
    for name, r in comparison['robots'].items():
        assert r['samples'] > 100, name       # compared over a real stretch of the run
        assert r['max_abs_D_difference'] <= 2 * r['b_D'], (name, r)
    print({n: round(r['max_abs_D_difference'], 4) for n, r in comparison['robots'].items()})


def test_followers_never_starved_of_the_leader_pose(netns_run):
    """Control loops subscribe best effort in realtime: a lost pose is skipped, not waited for.
    With reliable subscriptions, repairs held later poses back for more than leader_timeout and
    the followers commanded zero (5 times in a 60 s run with 10 % loss)."""
    _, out, _ = netns_run
    for log in sorted((out / 'loss0.1' / 'logs').glob('host*.log')):
        text = log.read_text()
        assert 'no leader pose' not in text, log
        assert 'jumped' not in text, log        # the leader's heading crossing pi is no jump


def test_loss_was_applied_and_every_message_crossed_a_veth(netns_run):
    proc, _, _ = netns_run
    # "fc123-h1: dropped 412 of 4120 incoming packets (10.0 %)", per namespace, lossy run only
    rates = [float(m) for m in re.findall(r'dropped \d+ of \d+ incoming packets \(([\d.]+) %\)',
                                          proc.stdout)]
    assert len(rates) == 3, proc.stdout
    assert all(7.0 <= r <= 13.0 for r in rates), rates


def test_checker_and_recorder_saw_every_robot_in_both_runs(netns_run):
    _, out, _ = netns_run
    for run in ('lossless', 'loss0.1'):
        checker = json.loads((out / run / 'checker_summary.json').read_text())
        report = json.loads((out / run / 'report' / 'summary.json').read_text())
        for name in ['leader', 'robot1', 'robot2', 'robot3', 'robot4', 'robot5']:
            # 100 Hz: at least 90 % of the run's commands and samples
            assert checker['robots'][name]['commands'] > 90 * DURATION, (run, name)
            assert report['robots'][name]['samples'] > 90 * DURATION, (run, name)
        assert checker['violating_robots'] == []


def test_namespaces_deleted_afterwards(netns_run):
    _, _, before = netns_run
    assert _namespaces() <= before
