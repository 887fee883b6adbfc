"""Recorded data is input too: a bag holding what a foreign node, a broken disk or a careless
user put there is analysed with what the nodes would refuse left out and counted, or refused
with one line; never a traceback (issue 22)."""
import json
import math
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose
from rclpy.serialization import serialize_message

from messages import odometry_cdr
from bag_helpers import command_cdr, run_in_process, simulated_bag
from formation_control.bag.reader import read_bag, read_raw
from formation_control.bag.writer import BagWriter
from formation_control.core.config.parser import load_scenario

ROOT = Path(__file__).resolve().parents[2]
EX2 = ROOT / 'config' / 'example2_pentagon.yaml'
EX3 = ROOT / 'config' / 'example3_square.yaml'
SECONDS = 2.0


@pytest.fixture(scope='module')
def clean_bag(tmp_path_factory):
    """2 s of Example 2 as the nodes record it, with its config."""
    return simulated_bag(tmp_path_factory.mktemp('clean') / 'bag', load_scenario(EX2), SECONDS,
                         config=EX2)


def with_messages(clean, path, extra, types=None):
    """``clean`` rewritten to ``path`` with ``extra`` [(topic, log time ns, CDR)] among its
    messages; ``types`` names the type of a new topic."""
    raw = read_raw(clean)
    writer = BagWriter(path, compression='none', chunk_size=1 << 20,
                       custom_data=read_bag(clean).custom_data)
    for topic, msgtype in {**raw.topic_types, **(types or {})}.items():
        writer.add_topic(topic, msgtype)
    messages = [(m.topic, m.log_time, m.data) for m in raw.messages] + list(extra)
    for topic, log_time, data in sorted(messages, key=lambda m: m[1]):
        writer.write(topic, log_time, data)
    writer.close()
    return path


def analyze(bag, *args):
    return run_in_process('analyze', bag, '--no-plots', '--no-offline', *args)


@pytest.mark.parametrize('name, data, reason', [
    ('nan pose', odometry_cdr(500_000_000, x=math.nan), 'not finite'),
    ('nan quaternion', odometry_cdr(500_000_000, q=(0.0, 0.0, math.nan, 1.0)), 'not finite'),
    ('1e308', odometry_cdr(500_000_000, x=1e308, y=-1e308), 'position beyond'),
    ('zero quaternion', odometry_cdr(500_000_000, q=(0.0, 0.0, 0.0, 0.0)), 'quaternion'),
    ('negative stamp', odometry_cdr(0, sec=-5), 'negative stamp'),
    ('nanosec', odometry_cdr(0, nanosec=2_000_000_000), 'nanosec out of range'),
    ('far future', odometry_cdr(100_000 * 1_000_000_000), 'stamp far outside the run'),
    ('undecodable', b'\x00\x01\x00\x00garbage', 'undecodable'),
    ('empty', b'', 'undecodable'),
])
def test_a_foreign_odometry_is_ignored_counted_and_said(clean_bag, tmp_path, name, data,
                                                        reason):
    """The run ends ok, the report says what was ignored, the data stays the nodes' own."""
    bag = with_messages(clean_bag, tmp_path / 'bag', [('/robot1/odom', 500_000_000, data)])
    out = tmp_path / 'report'
    proc = analyze(bag, '--out', out)
    assert proc.returncode == 0, proc.stderr
    assert 'Traceback' not in proc.stderr
    summary = json.loads((out / 'summary.json').read_text())
    ignored = summary['ignored_messages']['/robot1/odom']
    assert sum(ignored.values()) == 1 and reason in next(iter(ignored)), ignored
    assert any('/robot1/odom: 1 recorded message(s) ignored' in w for w in summary['warnings'])
    assert '1 recorded messages ignored' in proc.stdout
    report = (out / 'report.md').read_text()
    assert '1 recorded messages ignored, as the nodes would refuse them' in report
    track = read_bag(bag).robots['robot1']
    assert np.isfinite(track.x).all() and track.t.max() <= SECONDS + 1e-9


def test_the_same_bag_without_garbage_has_nothing_ignored(clean_bag, tmp_path):
    proc = analyze(clean_bag, '--out', tmp_path / 'r')
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((tmp_path / 'r' / 'summary.json').read_text())
    assert summary['ignored_messages'] == {} and 'ignored' not in proc.stdout


def test_a_topic_of_another_type_is_ignored_not_fatal(clean_bag, tmp_path):
    """PoseStamped where odometry belongs, Odometry where a command belongs."""
    from geometry_msgs.msg import PoseStamped
    pose = bytes(serialize_message(PoseStamped()))
    bag = with_messages(clean_bag, tmp_path / 'bag', [
        ('/robot9/odom', 10, pose), ('/robot9/cmd_vel', 20, odometry_cdr(20))],
        types={'/robot9/odom': 'geometry_msgs/msg/PoseStamped',
               '/robot9/cmd_vel': 'nav_msgs/msg/Odometry'})
    read = read_bag(bag)
    assert 'robot9' not in read.robots
    assert 'of type geometry_msgs/msg/PoseStamped' in next(iter(read.refused['/robot9/odom']))
    assert 'of type nav_msgs/msg/Odometry' in next(iter(read.refused['/robot9/cmd_vel']))
    assert analyze(bag, '--out', tmp_path / 'r').returncode == 0


def test_non_finite_commands_are_violations_and_said(clean_bag, tmp_path):
    """As the checker counts them: the robot refuses them, their controller broke w_max."""
    bag = with_messages(clean_bag, tmp_path / 'bag', [
        ('/robot2/cmd_vel', 505_000_000, command_cdr(505_000_000, math.inf))])
    read = read_bag(bag)
    assert read.refused['/robot2/cmd_vel'] == {'command not finite (a w_max violation)': 1}


def test_commands_on_one_repeated_stamp_are_said_to_be_one_sample(tmp_path):
    """801 commands stamped alike keep one sample, and the warning says so."""
    writer = BagWriter(tmp_path / 'bag', compression='none', chunk_size=1 << 16)
    writer.add_topic('/r1/cmd_vel', 'geometry_msgs/msg/TwistStamped')
    for k in range(801):
        writer.write('/r1/cmd_vel', k * 10_000_000, command_cdr(0, 0.1))
    writer.close()
    bag = read_bag(tmp_path / 'bag')
    assert bag.robots['r1'].cmd_t.size == 1 and bag.repeated['/r1/cmd_vel'] == 800
    assert bag.thin_lines() == ['/r1/cmd_vel: 800 of 801 messages repeat an earlier stamp: '
                                'only 1 sample(s) of it are used']


def test_a_bag_without_robot_data_is_exit_2(tmp_path):
    writer = BagWriter(tmp_path / 'bag', compression='none', chunk_size=1 << 16)
    writer.add_topic('/r1/odom', 'nav_msgs/msg/Odometry')
    writer.write('/r1/odom', 0, odometry_cdr(0, x=math.nan))
    writer.close()
    proc = analyze(tmp_path / 'bag', '--out', tmp_path / 'r')
    assert proc.returncode == 2 and 'no robot data' in proc.stderr
    assert len(proc.stderr.strip().splitlines()) <= 2, proc.stderr


def test_a_recorded_config_that_is_not_the_datas_is_exit_2(tmp_path):
    """Example 3's config recorded with pentagon data."""
    bag = simulated_bag(tmp_path / 'bag', load_scenario(EX2), SECONDS, config=EX3)
    proc = analyze(bag, '--out', tmp_path / 'r')
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert 'the config recorded with' in proc.stderr and 'does not match its data' in proc.stderr


@pytest.mark.parametrize('where', ['file', 'under a file', '/dev/null', '/proc/formation'])
def test_an_output_that_cannot_be_written_is_one_line_before_any_work(clean_bag, tmp_path,
                                                                      where):
    (tmp_path / 'f').write_text('x')
    out = {'file': tmp_path / 'f', 'under a file': tmp_path / 'f' / 'r'}.get(where, where)
    proc = analyze(clean_bag, '--out', out)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and '--out' in lines[0] and 'Traceback' not in proc.stderr


def test_several_far_stamps_on_one_topic_are_all_refused(clean_bag, tmp_path):
    """Two foreign stamps (1e5 s and 4.6e9 s) do not widen what counts as the run."""
    bag = with_messages(clean_bag, tmp_path / 'bag', [
        ('/formation/leader/odom', 10, odometry_cdr(10**14)),
        ('/formation/leader/odom', 20, odometry_cdr(2**62))])
    read = read_bag(bag)
    assert read.refused['/formation/leader/odom'] == {'stamp far outside the run': 2}
    assert read.robots['leader'].t.max() <= SECONDS + 1e-9
    assert analyze(bag, '--out', tmp_path / 'r').returncode == 0


@pytest.mark.parametrize('stamp', [505_000_000, 500_000_000])
def test_a_foreign_pose_1000_m_away_is_refused_as_a_spike(clean_bag, tmp_path, stamp):
    """At a stamp of its own, or at the stamp of a real pose and arriving before it."""
    bag = with_messages(clean_bag, tmp_path / 'bag',
                        [('/robot1/odom', stamp - 1, odometry_cdr(stamp, x=1000.0))])
    read = read_bag(bag)
    assert read.refused['/robot1/odom'] == {'pose far from its neighbours in time': 1}
    assert read.robots['robot1'].x.max() < 100.0
    assert read.robots['robot1'].t.size == int(round(SECONDS / 0.01)) + 1


def test_a_forged_pose_on_a_real_stamp_is_a_conflict_said_whatever_its_share(clean_bag,
                                                                             tmp_path):
    """A second message with the stamp of a real pose, 0.5 m off (under the spike filter):
    one stamp of 201, yet the report names it; a lockstep resend (the same bytes) is not."""
    stamp = 1_000_000_000
    real = read_bag(clean_bag).robots['robot1']
    k = int(round(stamp / 1e7))
    forged = odometry_cdr(stamp, x=float(real.x[k]) + 0.5, y=float(real.y[k]))
    bag = with_messages(clean_bag, tmp_path / 'bag', [('/robot1/odom', stamp - 1, forged)])
    read = read_bag(bag)
    assert read.conflicts == {'/robot1/odom': 1}
    assert any('/robot1/odom: 1 stamp(s) with messages that disagree' in line
               for line in read.thin_lines())
    proc = analyze(bag, '--out', tmp_path / 'r')
    assert proc.returncode == 0 and 'messages that disagree' in proc.stderr
    resent = [m for m in read_raw(clean_bag).messages if m.topic == '/robot1/odom'][k]
    again = with_messages(clean_bag, tmp_path / 'again', [('/robot1/odom', stamp + 1,
                                                           resent.data)])
    assert read_bag(again).conflicts == {}


def test_a_stream_stamped_beyond_the_run_is_refused_not_simulated(clean_bag, tmp_path):
    """The leader's odometry as four messages, the last at t = 2e5 s (its own stream too
    short to judge alone): refused against the other streams' span, and the offline
    comparison stays within the run."""
    raw = read_raw(clean_bag)
    path = tmp_path / 'bag'
    writer = BagWriter(path, compression='none', chunk_size=1 << 20,
                       custom_data=read_bag(clean_bag).custom_data)
    for topic, msgtype in raw.topic_types.items():
        writer.add_topic(topic, msgtype)
    kept = [(m.topic, m.log_time, m.data) for m in raw.messages
            if m.topic != '/formation/leader/odom']
    lone = [('/formation/leader/odom', t, odometry_cdr(t, x=10.0, y=0.0))
            for t in (0, 10_000_000, 20_000_000, 200_000 * 1_000_000_000)]
    for topic, log_time, data in sorted(kept + lone, key=lambda m: m[1]):
        writer.write(topic, log_time, data)
    writer.close()
    read = read_bag(path)
    assert read.refused['/formation/leader/odom'] == {
        "stamp outside the run's span (the other streams')": 1}
    assert read.robots['leader'].t.max() < 1.0
    proc = run_in_process('analyze', path, '--no-plots', '--out', tmp_path / 'r')
    assert proc.returncode == 0, proc.stderr


def test_a_chunk_that_decompresses_to_gigabytes_is_refused_before_it_does(tmp_path):
    """7 kB of zstd that expand to 200 MB of zeros: refused from its declared size, in
    milliseconds, and said."""
    import time
    from mcap.writer import CompressionType, Writer
    path = tmp_path / 'bomb.mcap'
    with path.open('wb') as handle:
        writer = Writer(handle, compression=CompressionType.ZSTD, chunk_size=1 << 31)
        writer.start()
        schema = writer.register_schema('std_msgs/msg/String', 'ros2msg', b'string data')
        channel = writer.register_channel('/x', 'cdr', schema)
        writer.add_message(channel, 0, bytes(200 << 20), 0)
        writer.finish()
    assert path.stat().st_size < 100_000
    start = time.process_time()
    raw = read_raw(path)
    assert time.process_time() - start < 1.0
    assert raw.messages == [] and raw.truncated
    assert 'uncompressed refused' in raw.reason


def test_a_bag_of_many_robots_is_answered_without_the_pairwise_separation(tmp_path):
    """More robots than MAX_PAIRWISE_FOLLOWERS (3 000 were 4.5e6 pairs, hours): the analysis
    leaves the pairwise separation out and says so."""
    import time
    path = tmp_path / 'many'
    writer = BagWriter(path, compression='none', chunk_size=1 << 22)
    robots = 300
    for k in range(robots):
        writer.add_topic(f'/r{k}/odom', 'nav_msgs/msg/Odometry')
    for step in range(3):
        for k in range(robots):
            t = step * 10_000_000
            writer.write(f'/r{k}/odom', t, odometry_cdr(t, x=float(k), y=0.0))
    writer.close()
    start = time.process_time()
    proc = analyze(path, '--out', tmp_path / 'r')
    assert proc.returncode == 0, proc.stderr
    assert '300 followers: the separation of every pair is left out' in proc.stderr
    assert time.process_time() - start < 30.0


def test_odometry_jumping_9_m_every_10th_message_is_refused_as_spikes(clean_bag, tmp_path):
    """Under the 10 m spike distance, but 9 m in the 40 ms of five samples: no robot's."""
    real = read_bag(clean_bag).robots['robot1']
    extra = []
    for k in range(5, real.t.size - 5, 10):
        stamp = int(round(float(real.t[k]) * 1e9))
        extra.append(('/robot1/odom', stamp - 1,
                      odometry_cdr(stamp, x=float(real.x[k]) + 9.0, y=float(real.y[k]))))
    bag = with_messages(clean_bag, tmp_path / 'bag', extra)
    read = read_bag(bag)
    assert read.refused['/robot1/odom'] == {'pose far from its neighbours in time': len(extra)}
    assert_allclose(read.robots['robot1'].x, real.x)


@pytest.mark.parametrize('shift_ns', [992 * 10**9, 2 * 10**18])
def test_a_whole_follower_stream_far_from_the_others_is_refused(clean_bag, tmp_path, shift_ns):
    """robot2's odometry, every message stamped 992 s (or 2e9 s) after the run: a 201-sample
    stream of its own, but not the run that the other streams agree on."""
    import struct
    raw = read_raw(clean_bag)
    moved = []
    for m in raw.messages:
        if m.topic == '/robot2/odom':
            sec, nanosec = struct.unpack_from('<iI', m.data, 4)
            sec, nanosec = divmod(sec * 10**9 + nanosec + shift_ns, 10**9)
            moved.append((m.topic, m.log_time + shift_ns,
                          m.data[:4] + struct.pack('<iI', min(sec, 2**31 - 1), nanosec)
                          + m.data[12:]))
    path = tmp_path / 'bag'
    writer = BagWriter(path, compression='none', chunk_size=1 << 20,
                       custom_data=read_bag(clean_bag).custom_data)
    for topic, msgtype in raw.topic_types.items():
        writer.add_topic(topic, msgtype)
    kept = [(m.topic, m.log_time, m.data) for m in raw.messages if m.topic != '/robot2/odom']
    for topic, log_time, data in sorted(kept + moved, key=lambda m: m[1]):
        writer.write(topic, log_time, data)
    writer.close()
    read = read_bag(path)
    assert read.refused['/robot2/odom'] == {
        "stamp outside the run's span (the other streams')": len(moved)}
    assert read.robots['robot2'].t.size == 0
    assert read.robots['robot1'].t.size == int(round(SECONDS / 0.01)) + 1


@pytest.mark.parametrize('mode, code', [('lockstep', 2), ('', 0), ('realtime', 0)])
def test_a_recorded_radius_that_is_not_the_datas_is_caught_by_the_replay(tmp_path, mode, code):
    """R_f 3 m recorded with the data of 2 m: the start poses, names and reference agree, but
    the offline simulation of the recorded config leaves the data by 0.1 m within 2 s. A
    lockstep run replays exactly: refused; a run of unknown mode: said; a realtime run
    replays only roughly: not judged."""
    import yaml
    tree = yaml.safe_load(EX2.read_text())
    tree['/**']['ros__parameters']['formation']['radius'] = 3.0
    claimed = tmp_path / 'claimed.yaml'
    claimed.write_text(yaml.safe_dump(tree, sort_keys=False))
    run = json.dumps({'time_mode': mode}) if mode else ''
    bag = simulated_bag(tmp_path / 'bag', load_scenario(EX2), SECONDS, config=claimed, run=run)
    proc = run_in_process('analyze', bag, '--no-plots', '--out', tmp_path / 'r')
    assert proc.returncode == code, proc.stderr
    if mode == 'lockstep':
        assert 'not the one this lockstep run was made with' in proc.stderr
        assert len(proc.stderr.strip().splitlines()) == 1
    said = 'the config does not reproduce the data: robot' in proc.stderr
    assert said == (mode == '')
    if mode == 'lockstep':
        again = run_in_process('analyze', bag, '--no-plots', '--out', tmp_path / 'r2',
                               '--override-recorded-config')
        assert again.returncode == 0 and 'does not reproduce' in again.stderr


def test_commands_another_node_sent_are_not_the_robots_violations(clean_bag, tmp_path):
    """A foreign node's commands on robot1's cmd_vel, stamped between its states (robot_sim
    does not follow them): not robot1's w_max violations, counted apart with their |omega|,
    and said on the result line and in the report; robot1's own commands all judged."""
    from formation_control.analysis.metrics import analyze_bag
    clean = analyze_bag(read_bag(clean_bag), load_scenario(EX2), compare_offline=False)
    assert clean.unanswered == [] and clean.robots['robot1'].unanswered_commands == 0
    flood = [('/robot1/cmd_vel', t, command_cdr(t, 50.0))
             for t in range(1_003_000_000, 1_203_000_000, 10_000_000)]        # 20, between
    bag = with_messages(clean_bag, tmp_path / 'bag', flood)
    analysis = analyze_bag(read_bag(bag), load_scenario(EX2), compare_offline=False)
    robot1 = analysis.robots['robot1']
    assert analysis.violating_robots == [] and robot1.omega_violation_steps == 0
    assert robot1.commands == clean.robots['robot1'].commands
    assert (robot1.unanswered_commands, robot1.unanswered_over_omega_max) == (20, 20)
    assert robot1.unanswered_max_abs_omega == 50.0
    assert analysis.unanswered == ["20 commands on robot1's cmd_vel answer none of its recorded "
                                   'states (another publisher, or states the bag lacks): not '
                                   'judged, 20 of them above w_max (|omega| up to 50 rad/s, '
                                   'robot1)']
    proc = analyze(bag, '--out', tmp_path / 'r')
    assert 'w_max violations: none; 20 commands on robot1' in proc.stdout
    assert '20 commands on robot1' in (tmp_path / 'r' / 'report.md').read_text()
