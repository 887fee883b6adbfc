"""Hardening at the boundaries, without a ROS graph: the one config validator (with fuzzing),
follower names, the ROS argument check, the input gates, bags with corrupt chunks, analyze of
a bag with a NaN command, short runs against a baseline."""
from __future__ import annotations

import json
import math
import random
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from bag_helpers import command_cdr, small_command_bag
import yaml
from numpy.testing import assert_allclose
from rclpy.serialization import serialize_message

from formation_control.bag.reader import BagReadError, read_bag, read_raw
from formation_control.bag.writer import BagWriter
from formation_control.core.config.parser import (load_scenario, read_params_file,
                                                  scenario_from_parameters)
from formation_control.core.config.errors import ParameterError
from formation_control.core.inputs.received import (AnswerDelays, CommandOrigin,
                                                    command_problem, Episodes, pose_problem,
                                                    PoseGate, PoseVerdict, StateEcho)
from formation_control.core.config.names import check_follower_name
from formation_control.nodes.plumbing.arguments import ArgumentError, checked_ros_args

ROOT = Path(__file__).resolve().parents[2]
EX1 = ROOT / 'config' / 'example1_single.yaml'
EX2 = ROOT / 'config' / 'example2_pentagon.yaml'


def _tree():
    return yaml.safe_load(EX2.read_text())


def _write(tmp_path, tree, name='c.yaml'):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(tree, sort_keys=False))
    return path


def _set(tree, dotted, value):
    node = tree['/**']['ros__parameters']
    parts = dotted.split('.')
    for part in parts[:-1]:
        node = node.setdefault(part, {})
    if value is DELETE:
        node.pop(parts[-1], None)
    else:
        node[parts[-1]] = value


DELETE = object()

#: (dotted key, value, what the one line must name): every one refused by every entry point.
BAD_CONFIGS = [
    ('duraton', 30.0, 'did you mean duration'),
    ('feasibilty.zeta', 0.01, 'feasibility.zeta'),
    ('robot.wheel_radus', 0.02, 'robot.wheel_radius'),
    ('formation.followers', ['röbot1', 'r2', 'r3', 'r4', 'r5'], 'ROS name'),
    ('formation.followers', ['1robot', 'r2', 'r3', 'r4', 'r5'], 'ROS name'),
    ('formation.followers', ['a__b', 'r2', 'r3', 'r4', 'r5'], 'ROS name'),
    ('formation.followers', ['formation', 'r2', 'r3', 'r4', 'r5'], 'taken'),
    ('formation.followers', ['r1', 'r1', 'r3', 'r4', 'r5'], 'unique'),
    ('formation.radius', 0.0, 'formation.radius'),
    ('formation.angles', [0.0, 0.0, 1.0, 2.0, 3.0], 'same point'),
    ('trajectory.period', 1e-9, 'trajectory.period'),
    ('trajectory.period', 0.05, 'sample times'),
    ('trajectory.center', [1e300, 0.0], 'trajectory.center'),
    ('trajectory.center', [0.0, 'a'], 'mix'),
    ('trajectory.center', [[0.0], [1.0]], 'flat list'),
    ('duration', 1e12, 'duration'),
    ('controller.sample_time', 1e-9, 'controller.sample_time'),
    ('robot.max_wheel_speed', math.nan, 'robot.max_wheel_speed'),
    ('robot.max_wheel_speed', 'fast', 'robot.max_wheel_speed'),
    ('leader.initial_pose', [0.0, 0.0], 'leader.initial_pose'),
    ('formation.initial_poses', [0.0] * 14, 'formation.initial_poses'),
]


@pytest.mark.parametrize('key, value, named', BAD_CONFIGS)
def test_bad_config_refused_with_one_line_everywhere(tmp_path, key, value, named):
    tree = _tree()
    _set(tree, key, value)
    path = _write(tmp_path, tree)
    with pytest.raises(ParameterError, match=named.replace('(', r'\(')):
        load_scenario(path)
    # a node's argument check: the same refusal before rclpy sees the file
    with pytest.raises(ArgumentError, match=named.replace('(', r'\(')):
        checked_ros_args(['exe', '--ros-args', '--params-file', str(path)])
    # the CLI: exit 2, one line on stderr, no traceback
    proc = subprocess.run([sys.executable, '-m', 'formation_control.cli.check_formation',
                           str(path)], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and 'Traceback' not in proc.stderr, proc.stderr
    assert named.split()[-1] in lines[0]


def test_collinear_waypoints_and_node_sections_refused(tmp_path):
    tree = _tree()
    _set(tree, 'trajectory', {'type': 'waypoints', 'waypoints': [0, 0, 1, 1, 2, 2, 3, 3],
                              'speed': 0.1})
    with pytest.raises(ParameterError, match='one line'):
        load_scenario(_write(tmp_path, tree))
    tree = _tree()
    tree['/robot1/robot_sim'] = {'ros__parameters': {'cmd_vel_timeout': 1.0}}
    with pytest.raises(ParameterError, match='node-specific section'):
        load_scenario(_write(tmp_path, tree))


def test_integers_accepted_wherever_floats_are_and_handed_to_rcl_as_floats(tmp_path):
    tree = _tree()
    _set(tree, 'trajectory.center', [0, 0.5])
    _set(tree, 'formation.radius', 2)
    path = _write(tmp_path, tree)
    sc = load_scenario(path)
    assert sc.trajectory.center == (0.0, 0.5)
    args = checked_ros_args(['exe', '--ros-args', '--params-file', str(path)])
    copy = yaml.safe_load(Path(args[3]).read_text())['/**']['ros__parameters']
    assert copy['trajectory']['center'] == [0.0, 0.5]
    assert all(isinstance(v, float) for v in copy['trajectory']['center'])
    assert isinstance(copy['formation']['radius'], float)
    assert scenario_from_parameters(read_params_file(args[3])) == sc


def test_unknown_option_and_missing_file_refused():
    with pytest.raises(ArgumentError, match='did you mean cmd_vel_timeout'):
        checked_ros_args(['exe', '--ros-args', '-p', 'cmd_vel_timout:=1.0'])
    with pytest.raises(ArgumentError, match='not found'):
        checked_ros_args(['exe', '--ros-args', '--params-file', '/nonexistent/c.yaml'])
    assert checked_ros_args(['exe', '--ros-args', '-p', 'use_sim_time:=true',
                             '-r', '__ns:=/r1']) == ['exe', '--ros-args', '-p',
                                                     'use_sim_time:=true', '-r', '__ns:=/r1']


@pytest.mark.parametrize('name', ['r1', 'alpha', 'tb1', 'Bot_4', '_x', 'a' * 64])
def test_valid_follower_names(name):
    assert check_follower_name(name) == name


@pytest.mark.parametrize('name', ['röbot1', '1r', 'a-b', 'a/b', '', 'a__b', 'a' * 65, 'leader'])
def test_invalid_follower_names(name):
    with pytest.raises(ParameterError):
        check_follower_name(name)


def _mutations(rng):
    """Random damage to one key of Example 2: garbage of every kind a user can type."""
    flat = read_params_file(EX2)
    keys = sorted(flat)
    garbage = [None, 0, -1, 1e308, -1e308, math.inf, math.nan, 'x', '', True, [], [1],
               [0, 'a'], [[1, 2]], {'a': 1}, 1e-300, 3, [1e300, 1e300], ['a', 'b'],
               [0.0] * 7, 12345678901234567890]
    for _ in range(300):
        tree = _tree()
        key = rng.choice(keys + ['formation.offsets', 'trajectory.waypoints', 'unknown.key'])
        _set(tree, key, DELETE if rng.random() < 0.1 else rng.choice(garbage))
        yield key, tree


def test_config_fuzz_never_crashes_and_every_entry_point_agrees(tmp_path):
    """300 generated configs: each is accepted or refused with ParameterError, and the node's
    argument check refuses exactly the ones the validator refuses at the file level."""
    rng = random.Random(1234)
    tried = refused = accepted = 0
    for i, (key, tree) in enumerate(_mutations(rng)):
        path = _write(tmp_path, tree, f'c{i}.yaml')
        tried += 1
        try:
            load_scenario(path)
        except ParameterError as exc:
            refused += 1
            assert '\n' not in str(exc)
            with pytest.raises(ArgumentError, match=str(exc.name).replace('.', r'\.')):
                checked_ros_args(['exe', '--ros-args', '--params-file', str(path)])
            continue
        accepted += 1
        checked_ros_args(['exe', '--ros-args', '--params-file', str(path)])
    print(f'config fuzz: {tried} tried, {refused} refused cleanly, {accepted} accepted')
    assert tried == refused + accepted and refused > 100 and accepted > 10


# --- input gates ---------------------------------------------------------------------------------
def test_state_echo_tells_own_commands_from_foreign_ones():
    echo = StateEcho(window=4)
    for stamp in (10, 20, 30):
        echo.published(stamp)
    assert echo.classify(20) is CommandOrigin.OWN
    assert echo.classify(20) is CommandOrigin.REPEAT          # answered already: the first one won
    assert echo.classify(25) is CommandOrigin.FOREIGN         # answers no state
    assert echo.classify(40) is CommandOrigin.EARLY           # newer than every state
    for stamp in (40, 50, 60, 70):
        echo.published(stamp)
    # out of the window: memory stays bounded
    assert echo.classify(10) is CommandOrigin.FOREIGN
    assert len(echo) == 4


def test_answer_delays_time_the_first_answer_of_each_state_received():
    delays = AnswerDelays(late_after=0.01, window=3)
    delays.state(10, 1.000)
    delays.state(10, 1.500)                       # seen before: keeps its first arrival
    delays.state(20, 1.010)
    assert delays.command(10, 1.004) == pytest.approx(0.004)
    assert delays.command(10, 1.100) is None      # answered before (a repeat, a second node)
    assert delays.command(15, 1.100) is None      # answers no state received
    assert delays.command(20, 1.035) == pytest.approx(0.025)
    assert (delays.timed, delays.late) == (2, 1)
    assert delays.longest == pytest.approx(0.025)
    for stamp in (30, 40, 50, 60):
        delays.state(stamp, 2.0)
    assert delays.command(30, 9.0) is None        # out of the window: memory stays bounded
    assert delays.command(60, 1.9) == 0.0         # before its state (clock steps): no delay
    assert (delays.timed, delays.late) == (3, 1)


def test_pose_gate_keeps_one_stream_when_several_publish():
    gate = PoseGate(v_max=0.5, omega_max=10.0)
    ns = 10_000_000
    one, two = (lambda: 1), (lambda: 2)
    assert gate.offer((0.0, 0.0, 0.0), 0, one) is PoseVerdict.TAKE
    assert gate.offer((0.004, 0.0, 0.0), ns, two) is PoseVerdict.TAKE
    # a second leader elsewhere
    assert gate.offer((5.0, 5.0, 0.0), 2 * ns, two) is PoseVerdict.FOREIGN
    assert gate.offer((0.004, 0.0, 0.0), ns, two) is PoseVerdict.STALE
    assert gate.offer((0.008, 0.0, 0.0), 3 * ns, two) is PoseVerdict.TAKE
    # alone: a restart, taken
    assert gate.offer((5.0, 5.0, 0.0), 4 * ns, one) is PoseVerdict.JUMP
    assert gate.last == (5.0, 5.0, 0.0)


def test_field_checks():
    assert pose_problem(0.0, 0.0, 0.0, 0.0, 0.0, 1.0) is None
    assert pose_problem(math.nan, 0.0, 0.0, 0.0, 0.0, 1.0) == 'not finite'
    assert 'quaternion' in pose_problem(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert 'position' in pose_problem(1e7, 0.0, 0.0, 0.0, 0.0, 1.0)
    assert command_problem(0.1, 1.0, 0.52, 11.5) is None
    assert command_problem(0.1, math.inf, 0.52, 11.5) == 'not finite'
    assert command_problem(0.1, 2000.0, 0.52, 11.5) == 'beyond 100 x the wheel limits'
    assert command_problem(60.0, 0.0, 0.52, 11.5) == 'beyond 100 x the wheel limits'
    assert command_problem(0.1, 1000.0, 0.52, 11.5) is None       # clamped, and flagged


def test_episodes_give_one_line_per_episode_under_flapping_input():
    clock = [0.0]
    ep = Episodes(quiet=1.0, now=lambda: clock[0])
    starts = ends = 0
    for i in range(300):                         # bad, good, bad, good ... every 10 ms
        clock[0] = i * 0.01
        if i % 2 == 0:
            starts += ep.seen('bad')
        elif ep.clear('bad') is not None:
            ends += 1
    assert (starts, ends) == (1, 0)
    clock[0] = 10.0
    episode = ep.clear('bad')
    assert episode is not None and episode.count == 150


# --- bags --------------------------------------------------------------------------------------
def test_a_corrupt_chunk_loses_only_that_chunk(tmp_path):
    src = tmp_path / 'bag'
    small_command_bag(src)
    mcap = src / 'bag_0.mcap'
    size = mcap.stat().st_size
    total = len(read_raw(src).messages)
    assert total == 3000
    rng = random.Random(7)
    worst = 0
    offsets = sorted(rng.sample(range(8, size - 8), 40))
    for offset in offsets:
        bad = tmp_path / f'flip{offset}'
        shutil.copytree(src, bad)
        data = bytearray((bad / 'bag_0.mcap').read_bytes())
        data[offset] ^= 1 << rng.randrange(8)
        (bad / 'bag_0.mcap').write_bytes(bytes(data))
        try:
            raw = read_raw(bad)
        except BagReadError:
            continue                              # the file header itself: one clear error
        lost = total - len(raw.messages)
        assert lost == 0 or raw.truncated
        worst = max(worst, lost)
        shutil.rmtree(bad)
    # a 4 KiB chunk holds about 100 of these messages: never more than one chunk lost
    print(f'bag corruption: 40 flipped bits, at most {worst} of {total} messages lost')
    assert worst <= 200, worst


def test_a_chunk_whose_opcode_reads_footer_loses_that_chunk_and_says_so(tmp_path):
    """One bit turns a chunk's opcode (0x06) into the footer's (0x02): reading used to stop
    there as at the end of the file, and 2 886 of 3 000 messages went silently (seen once in
    CI, where the random flips of the test above hit it). A footer that is not followed by
    the file's closing magic is a corrupt record: that chunk is lost, and the bag says it is
    truncated."""
    import struct
    src = tmp_path / 'bag'
    small_command_bag(src)
    data = bytearray((src / 'bag_0.mcap').read_bytes())
    pos, chunks = 8, []
    while len(chunks) < 12:                   # walk the top-level records to the 12th chunk
        if data[pos] == 0x06:
            chunks.append(pos)
        pos += 9 + struct.unpack_from('<Q', data, pos + 1)[0]
    data[chunks[-1]] ^= 0x04
    (src / 'bag_0.mcap').write_bytes(bytes(data))
    raw = read_raw(src)
    assert raw.truncated and '1 corrupt chunk(s) or record(s) skipped' in raw.reason
    assert 2800 <= len(raw.messages) < 3000


def test_malformed_metadata_is_one_line_exit_2(tmp_path):
    src = tmp_path / 'bag'
    small_command_bag(src, 10)
    (src / 'metadata.yaml').write_text('rosbag2_bagfile_information: [1, 2')
    with pytest.raises(BagReadError, match='not rosbag2 metadata'):
        read_raw(src)
    proc = subprocess.run([sys.executable, '-m', 'formation_control.cli.analyze', str(src),
                           '--no-plots'], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1, proc.stderr


def test_analyze_counts_a_non_finite_command_as_a_violation(tmp_path):
    bag = tmp_path / 'bag'
    writer = BagWriter(bag, compression='none', chunk_size=1 << 16)
    writer.add_topic('/r1/cmd_vel', 'geometry_msgs/msg/TwistStamped')
    writer.add_topic('/r1/odom', 'nav_msgs/msg/Odometry')
    for k, omega in enumerate([0.1, 0.2, math.nan, 0.1, math.inf, 0.0]):
        writer.write('/r1/cmd_vel', k * 10_000_000, command_cdr(k * 10_000_000, omega))
    writer.close()
    out = tmp_path / 'report'
    proc = subprocess.run([sys.executable, '-m', 'formation_control.cli.analyze', str(bag),
                           '--config', str(EX1), '--no-offline', '--no-plots', '--out',
                           str(out)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert 'r1 (2 steps)' in proc.stdout
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['robots']['r1']['omega_violation_steps'] == 2
    assert_allclose(summary['robots']['r1']['max_abs_omega_cmd'], 0.2)
    assert np.isfinite(read_bag(bag).robots['r1'].cmd_t).all()


def test_short_run_gets_a_verdict_not_nan(tmp_path):
    from formation_control.analysis.compare import compare_runs
    from formation_control.analysis.metrics import analyze_bag
    from formation_control.core.simulation.simulator import simulate
    sc = load_scenario(EX2)
    bag = tmp_path / 'bag'
    writer = BagWriter(bag, compression='none', chunk_size=1 << 20)
    from nav_msgs.msg import Odometry
    writer.add_topic('/formation/leader/odom', 'nav_msgs/msg/Odometry')
    writer.add_topic('/robot1/odom', 'nav_msgs/msg/Odometry')
    result = simulate(sc, duration=5.0)
    for k, t in enumerate(result.t):
        for i, topic in ((0, '/formation/leader/odom'), (1, '/robot1/odom')):
            msg = Odometry()
            ns = int(round(t * 1e9))
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)
            msg.pose.pose.position.x = float(result.history[k, i, 0])
            msg.pose.pose.position.y = float(result.history[k, i, 1])
            msg.pose.pose.orientation.z = math.sin(result.history[k, i, 2] / 2)
            msg.pose.pose.orientation.w = math.cos(result.history[k, i, 2] / 2)
            writer.write(topic, ns, serialize_message(msg))
    writer.close()
    run = analyze_bag(read_bag(bag), sc, compare_offline=True)
    comparison = compare_runs(run, run)
    r = comparison.robots['robot1']
    assert not r.judged and r.reason.startswith('too short to judge') and 'b_D' in r.reason
    assert not comparison.within           # too short to judge any robot: not a pass
    json.dumps(comparison.to_dict(), allow_nan=False)


def test_a_simulation_larger_than_the_memory_is_refused_up_front(tmp_path):
    tree = _tree()
    _set(tree, 'duration', 9.0e6)            # 9e8 steps of 6 robots: hundreds of GiB
    path = _write(tmp_path, tree)
    proc = subprocess.run([sys.executable, '-m', 'formation_control.cli.simulate', str(path),
                           '--out', str(tmp_path / 'sim')], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 2, proc.stderr
    line = proc.stderr.strip()
    assert '\n' not in line and 'GiB' in line and 'left' in line, line


def test_a_replay_slower_than_asked_says_so():
    """The replay's last line: the factor reached, and a warning when it is below 0.8 of the
    rate asked (a 60 s bag asked at 50x took 4.7 s: 12.7x, and said only that)."""
    from formation_control.nodes.recording.replay import completion_line
    line, slow = completion_line(183856, 4.72, 60.0, 50.0)
    assert slow and line == ('replay complete: 183856 messages in 4.72 s (12.71x of the bag\'s '
                             'time): slower than the 50x asked (short of CPU, or more than '
                             'one message a topic a millisecond)')
    assert completion_line(183856, 12.0, 60.0, 5.0) == (
        'replay complete: 183856 messages in 12.00 s (5.00x of the bag\'s time)', False)
    assert completion_line(1, 0.0, 0.0, 1.0) == ('replay complete: 1 message in 0.00 s', False)
