"""The run script at its edges: arguments are data, everything is checked before a node starts,
runs are isolated (two at once both equal the offline simulator), a formation already on a
user-given domain is refused."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import time
from pathlib import Path

import pytest
import rclpy
import yaml

from bag_helpers import topic_sequences
from test_system import assert_bag_equals_offline, processes_with_domain

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / 'scripts' / 'run_formation.sh'
EX2 = ROOT / 'config' / 'example2_pentagon.yaml'


@pytest.fixture
def env():
    if shutil.which('ros2') is None:
        pytest.skip('ros2 is not on PATH: run through scripts/test.sh')
    out = dict(os.environ)
    out.pop('ROS_DOMAIN_ID', None)
    return out


#: Example 2's followers near their slots, headings that make the paper's law exceed w_max
#: from t = 0.84 s: the checker's markers then draw violations too.
NEAR_SLOT_STARTS = [9.939, 2.287, 0.933, 8.032, 0.861, -3.132, 8.735, -1.335, -1.169,
                    10.931, -1.763, -0.18, 12.162, 0.667, 1.3]


def _named_config(tmp_path, names, starts=None):
    tree = yaml.safe_load(EX2.read_text())
    tree['/**']['ros__parameters']['formation']['followers'] = names
    if starts is not None:
        tree['/**']['ros__parameters']['formation']['initial_poses'] = starts
    tree['/**']['ros__parameters']['trajectory']['center'] = [0, 0]      # integers: accepted
    path = tmp_path / 'named.yaml'
    path.write_text(yaml.safe_dump(tree, sort_keys=False))
    return path


@pytest.mark.parametrize('args, named', [
    (['--duration', 'abc'], "--duration 'abc'"),
    (['--duration', '-3'], '--duration'),
    (['--duration', "1'))) + __import__('os').system('touch INJECTED'))#"], '--duration'),
    (['--timeout', 'nan'], '--timeout'),
    (['--executor', 'fast'], '--executor'),
    (['-p', 'cmd_vel_timout:=1.0'], 'did you mean cmd_vel_timeout'),
    (['--processes', 'two'], '--processes'),
])
@pytest.mark.untimed
def test_bad_arguments_end_the_script_before_anything_starts(env, tmp_path, args, named):
    out = tmp_path / 'run'
    proc = subprocess.run([str(SCRIPT), str(EX2), '--out', str(out), *args], env=env,
                          cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    lines = [line for line in proc.stderr.splitlines() if not line.startswith('setup.sh')]
    assert len(lines) == 1 and named in lines[0], proc.stderr
    assert not out.exists()                       # nothing started, nothing written
    assert not (tmp_path / 'INJECTED').exists() and not (ROOT / 'INJECTED').exists()


@pytest.mark.untimed
def test_a_second_setup_waits_for_the_first(env, tmp_path):
    """Two runs started together after a change both ran setup.sh, and the second failed
    half-way through the first one's build: a setup waits while another holds its lock."""
    if shutil.which('flock') is None:
        pytest.skip('no flock on this machine: setup.sh takes no lock')
    held, released = tmp_path / 'held', tmp_path / 'released'
    holder = subprocess.Popen(['flock', str(ROOT / '.setup.lock'), '-c',
                               f'touch {held}; sleep 3; touch {released}'])
    try:
        deadline = time.monotonic() + 60
        while not held.exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        assert held.exists(), 'the holder never took the lock'
        proc = subprocess.run([str(ROOT / 'scripts' / 'setup.sh')], env=env,
                              capture_output=True, text=True, timeout=300)
        assert proc.returncode == 0, proc.stdout + proc.stderr
        assert released.exists(), 'setup.sh went on while another setup held the lock'
        assert 'another setup.sh is running' in proc.stdout
    finally:
        holder.kill()
        holder.wait()


@pytest.mark.parametrize('name', ['robot 1', 'robot9', 'Scout-B'])
@pytest.mark.untimed
def test_run_follower_refuses_a_name_that_is_not_a_follower(ros_env, name):
    """One line before anything starts (a name with a space was a traceback of rcl's
    start-up)."""
    proc = subprocess.run([str(ROOT / 'scripts' / 'run_follower.sh'), name], env=ros_env,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    lines = [line for line in proc.stderr.splitlines() if not line.startswith('setup.sh')]
    assert lines == [f"run_follower.sh: '{name}' is not a follower of {EX2} "
                     '(formation.followers: robot1,robot2,robot3,robot4,robot5)'], proc.stderr


@pytest.mark.untimed
def test_run_follower_stops_the_robot_when_its_controller_is_refused(ros_env):
    """A refused parameter ends follower_controller at start-up: the robot it would drive is
    stopped too and the script ends with 1, instead of running on without its controller."""
    proc = subprocess.run([str(ROOT / 'scripts' / 'run_follower.sh'), 'robot1', '--',
                           '-p', 'leader_timeout:=-5'], env=ros_env, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert 'leader_timeout = -5: must be in [0, 3600] s' in proc.stderr
    assert 'run_follower.sh: a node of robot1 ended with exit 2: stopping the other' in \
        proc.stderr


@pytest.mark.untimed
def test_bad_config_ends_the_script_with_one_line(env, tmp_path):
    tree = yaml.safe_load(EX2.read_text())
    tree['/**']['ros__parameters']['duraton'] = 30.0
    config = tmp_path / 'typo.yaml'
    config.write_text(yaml.safe_dump(tree))
    proc = subprocess.run([str(SCRIPT), str(config), '--out', str(tmp_path / 'run')], env=env,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert 'duraton' in proc.stderr and 'did you mean duration' in proc.stderr
    assert not (tmp_path / 'run').exists()


@pytest.mark.untimed
def test_two_runs_at_once_are_isolated_and_both_equal_the_offline_simulator(env, tmp_path):
    """Two shells, no ROS_DOMAIN_ID, followers named their own way, output folders with a
    space, '#', '$' and quotes: each run takes a domain of its own and records exactly its
    own formation; and the two lockstep bags are the same, every topic's messages (log time,
    CDR bytes) in the same order, the repeats of a re-sent tick aside (they failed this on
    a fresh clone once): /tf, which six processes write, /diagnostics, whose arrays
    are of the steps before their stamp, and the markers with violations included. One run
    in one process, the other with a process per node (its robots' TF arrive in any order,
    its checker takes its topics in any order): the bag does not depend on the layout."""
    config = _named_config(tmp_path, ['r1', 'alpha', 'tb1', 'Bot_4', 'x5'], NEAR_SLOT_STARTS)
    outs = [tmp_path / "run #1 $HOME 'a'", tmp_path / 'run "2" b']
    procs = [subprocess.Popen([str(SCRIPT), str(config), '--lockstep', '--duration', '4',
                               '--out', str(out), '--no-analyze', *layout], env=env,
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
             for out, layout in zip(outs, (['--single-process'], []))]
    outputs = [p.communicate(timeout=600)[0] for p in procs]
    domains = []
    for proc, out, output in zip(procs, outs, outputs):
        assert proc.returncode == 0, output
        assert 'checker: w_max exceeded by' in output, output     # the paper's law, near D = 0
        line = next(x for x in output.splitlines() if 'ROS_DOMAIN_ID=' in x)
        domains.append(line.rsplit('ROS_DOMAIN_ID=', 1)[1].rstrip(')'))
        worst = assert_bag_equals_offline(out / 'bag', config, 4.0)
        print(f'concurrent run {out.name!r}: {line.strip()}; max |pose - offline| = {worst:.2e}')
        meta = yaml.safe_load((out / 'bag' / 'metadata.yaml').read_text())
        counts = {t['topic_metadata']['name']: t['message_count']
                  for t in meta['rosbag2_bagfile_information']['topics_with_message_count']}
        assert counts['/tb1/cmd_vel'] > 0 and not any('robot' in t for t in counts)
        summary = json.loads((out / 'checker_summary.json').read_text())
        assert summary['foreign_publishers'] == []
        assert summary['robots']['Bot_4']['commands'] == 401
    assert domains[0] != domains[1]
    first, second = (topic_sequences(out / 'bag') for out in outs)
    assert set(first) == set(second) and {'/formation/markers', '/diagnostics', '/tf'} <= set(
        first)
    differ = [topic for topic in first if first[topic] != second[topic]]
    assert not differ, differ
    for domain in domains:     # (the next run of another test may have the domain already)
        assert processes_with_domain(domain, mentioning=str(config)) == []


def test_a_formation_on_a_given_domain_is_refused(env, tmp_path):
    """ROS_DOMAIN_ID set by the user and a formation's node already on it: exit 2, one line,
    before anything starts. Timed: the script's probe gives discovery 2 s."""
    domain = 231
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    node = rclpy.create_node('virtual_leader', context=context)
    try:
        time.sleep(1.0)
        env['ROS_DOMAIN_ID'] = str(domain)
        proc = subprocess.run([str(SCRIPT), str(EX2), '--lockstep', '--duration', '1', '--out',
                               str(tmp_path / 'run')], env=env, capture_output=True, text=True,
                              timeout=120)
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert f'another formation is running on ROS_DOMAIN_ID={domain}' in proc.stderr
    assert '/virtual_leader' in proc.stderr
    assert not (tmp_path / 'run').exists()


@pytest.mark.untimed
def test_an_existing_out_is_refused_unless_force(env, tmp_path):
    out = tmp_path / 'run'
    out.mkdir()
    (out / 'notes.txt').write_text('mine')
    proc = subprocess.run([str(SCRIPT), str(EX2), '--lockstep', '--duration', '0.5', '--out',
                           str(out)], env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and 'exists' in proc.stderr and '--force' in proc.stderr
    assert sorted(p.name for p in out.iterdir()) == ['notes.txt']      # not a byte changed
    proc = subprocess.run([str(SCRIPT), str(EX2), '--lockstep', '--duration', '0.5', '--out',
                           str(out), '--force', '--no-analyze', '--single-process'], env=env,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert (out / 'notes.txt').read_text() == 'mine' and (out / 'bag').is_dir()
    assert proc.stdout.strip().splitlines()[-1].startswith('run_formation: ok (exit 0)')


@pytest.mark.untimed
def test_a_failed_node_makes_the_last_line_say_failed(env, tmp_path):
    """A node that refuses at start what only it can judge (a robot_name that is no follower
    of the config: the run plan checks an option's own rules, not the graph): exit 1, the last
    line names it. A value no node takes (cmd_vel_timeout:=-1) is refused before anything
    starts, exit 2."""
    proc = subprocess.run([str(SCRIPT), str(EX2), '--lockstep', '--duration', '1', '--out',
                           str(tmp_path / 'run'), '-p', 'robot_name:=ghost'], env=env,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    last = proc.stdout.strip().splitlines()[-1]
    assert last.startswith('run_formation: FAILED (exit 1): robot'), last
    assert 'ghost' in proc.stderr
    assert 'report in' not in proc.stdout
    refused = subprocess.run([str(SCRIPT), str(EX2), '--lockstep', '--duration', '1', '--out',
                              str(tmp_path / 'run2'), '-p', 'cmd_vel_timeout:=-1'], env=env,
                             capture_output=True, text=True, timeout=120)
    assert refused.returncode == 2 and not (tmp_path / 'run2').exists()
    assert refused.stderr.strip() == ('run_formation.sh: -p cmd_vel_timeout:=-1: must be in '
                                      '[0, 3600] s')
