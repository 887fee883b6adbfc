"""Whole-system tests through scripts/run_formation.sh, on a DDS domain of the test's own.
Lockstep Example 3 (every node its own process started with `ros2 run`) and Example 2 (every
node in one process) for 22 s of simulated time (checker, recorder, analyze, the bag against
the offline simulator, two independent MCAP readers), a ground station apart from its robots,
realtime Example 2 runs in both layouts, and Ctrl-C."""
import json
import os
import re
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
import yaml
from mcap.reader import make_reader
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rosbags.highlevel import AnyReader

from formation_control.bag.reader import read_bag
from formation_control.core.config.parser import load_scenario
from formation_control.core.simulation.simulator import simulate
from formation_control.nodes.checker.checker import Checker
from formation_control.nodes.recording.replay import Replay, finished
from formation_control.presentation.checker_line import late_part, rate_part
from ros_helpers import destroy, new_context, overrides, spin_until

from conftest import EX2, EX3, LOCKSTEP_SECONDS, ROOT, SCRIPT, run_script  # noqa: F401


def processes_with_domain(domain, mentioning=''):
    """PIDs of live processes whose environment has ROS_DOMAIN_ID=domain (our nodes), and
    whose command line has ``mentioning`` in it (a run's params file, say)."""
    found = []
    needle = f'ROS_DOMAIN_ID={domain}'.encode()
    for pid in os.listdir('/proc'):
        if not pid.isdigit() or int(pid) == os.getpid():
            continue
        try:
            environ = Path(f'/proc/{pid}/environ').read_bytes().split(b'\0')
            cmdline = Path(f'/proc/{pid}/cmdline').read_bytes()
        except OSError:
            continue
        if needle in environ and b'formation_control' in cmdline and \
                mentioning.encode() in cmdline:
            found.append(int(pid))
    return found


def assert_bag_equals_offline(bag_dir, config, seconds, tol=1e-9):
    bag = read_bag(bag_dir)
    scenario = load_scenario(config)
    offline = simulate(scenario, duration=seconds)
    steps = int(round(seconds / scenario.controller.sample_time))
    worst = 0.0
    for i, name in enumerate(offline.names):
        track = bag.robots[name]
        k = np.rint(track.t / scenario.controller.sample_time).astype(int)
        assert np.array_equal(k, np.arange(steps + 1)), f'{name}: steps missing or repeated'
        ref = offline.history[k, i, :3]
        dtheta = np.angle(np.exp(1j * (track.theta - ref[:, 2])))
        worst = max(worst, float(np.max(np.abs(track.x - ref[:, 0]))),
                    float(np.max(np.abs(track.y - ref[:, 1]))), float(np.max(np.abs(dtheta))))
    assert worst < tol, worst
    return worst


@pytest.mark.untimed
@pytest.mark.xdist_group('example_runs')   # one worker builds the shared lockstep runs
def test_example3_lockstep_checker_flags_follower2_only(ex3_run):
    proc, out, env = ex3_run
    assert proc.returncode == 0, proc.stdout + proc.stderr
    summary = json.loads((out / 'checker_summary.json').read_text())
    assert summary['violating_robots'] == ['robot2']
    robot2 = summary['robots']['robot2']
    assert robot2['first_omega_violation_time'] < LOCKSTEP_SECONDS
    offline = simulate(load_scenario(EX3), duration=LOCKSTEP_SECONDS)
    omega = np.abs(offline.column('omega_cmd')[:, offline.names.index('robot2')])
    offline_steps = np.nonzero(omega > offline.omega_max)[0].tolist()
    assert robot2['violation_step_indices'] == offline_steps
    assert 'w_max exceeded by robot2' in proc.stdout
    assert processes_with_domain(env['ROS_DOMAIN_ID']) == []


@pytest.mark.untimed
@pytest.mark.xdist_group('example_runs')   # one worker builds the shared lockstep runs
def test_example3_bag_equals_offline_simulator(ex3_run):
    _, out, _ = ex3_run
    assert_bag_equals_offline(out / 'bag', EX3, LOCKSTEP_SECONDS)


@pytest.mark.untimed
@pytest.mark.xdist_group('example_runs')   # one worker builds the shared lockstep runs
def test_example3_analyze_matches_checker_and_figures_exist(ex3_run):
    _, out, _ = ex3_run
    report = json.loads((out / 'report' / 'summary.json').read_text())
    checker = json.loads((out / 'checker_summary.json').read_text())
    assert report['violating_robots'] == ['robot2']
    assert report['truncated'] is False
    assert (report['robots']['robot2']['violation_step_indices']
            == checker['robots']['robot2']['violation_step_indices'])
    assert report['robots']['robot2']['max_pose_deviation_from_offline'] < 1e-9
    for name in ('trajectories', 'errors', 'bounds', 'velocities', 'wheels'):
        png = out / 'report' / f'{name}.png'
        assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
        assert png.stat().st_size > 10_000
    assert 'robot2' in (out / 'report' / 'report.md').read_text()


@pytest.mark.untimed
@pytest.mark.xdist_group('example_runs')   # one worker builds the shared lockstep runs
def test_example3_run_is_described_in_the_bag_and_the_report(ex3_run, tmp_path):
    """run_formation.sh says what it ran (run.json, and with the bag); analyze without
    --config uses the config recorded with the bag; the report says what was run."""
    from formation_control.cli import analyze
    _, out, _ = ex3_run
    run = json.loads((out / 'run.json').read_text())
    assert run['config'] == 'example3_square.yaml' and run['time_mode'] == 'lockstep'
    assert run['layout'] == 'one process per node' and run['followers'].count(',') == 3
    assert re.match(r'^[0-9a-f]{7,}', run['commit']) and run['date'].endswith('Z')
    report = (out / 'report' / 'report.md').read_text()
    for row in ('| config | `example3_square.yaml` |', '| time mode | lockstep |',
                '| layout | one process per node |', f'| date | {run["date"]} |'):
        assert row in report, row
    assert analyze.main([str(out / 'bag'), '--out', str(tmp_path / 'r'), '--no-plots',
                         '--no-offline']) == 0
    summary = json.loads((tmp_path / 'r' / 'summary.json').read_text())
    assert summary['config'] == 'recorded with the run (example3_square.yaml)'
    assert summary['run'] == run
    assert (summary['robots']['robot2']['violation_step_indices']
            == json.loads((out / 'report' / 'summary.json').read_text())[
                'robots']['robot2']['violation_step_indices'])


@pytest.mark.untimed
@pytest.mark.xdist_group('example_runs')   # one worker builds the shared lockstep runs
def test_replay_into_a_fresh_checker_gives_the_same_summary(ex3_run):
    """At twice the speed it was recorded at. A replay publishes at most one message per topic
    per timer call (the checker, in the same executor, takes one per topic a turn): a machine
    too busy for 2x makes the replay slower, not lossy (it published everything due in one
    call before, and at 3x beside two busy processes the checker lost 307 of the leader's
    commands)."""
    _, out, _ = ex3_run
    recorded = json.loads((out / 'checker_summary.json').read_text())
    ctx = new_context()
    try:
        params = overrides(EX3, time_mode='lockstep')
        checker = Checker(context=ctx, parameter_overrides=params)
        replay = Replay(context=ctx, parameter_overrides=[
            Parameter('bag', value=str(out / 'bag')), Parameter('rate', value=2.0),
            Parameter('topics_regex', value=r'cmd_vel$|odom$'),
            Parameter('start_delay', value=0.2),
            Parameter('wait_for_subscribers', value=True)])
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(checker)
        executor.add_node(replay)
        assert spin_until(executor, lambda: finished(replay), 60.0)

        def caught_up():
            # the replay is done; the checker may still hold messages in its queues
            robots = checker.summary()['robots']
            return all(robots[n]['commands'] >= r['commands']
                       for n, r in recorded['robots'].items())
        spin_until(executor, caught_up, 30.0)
        summary = checker.summary()
        destroy(executor, [checker, replay])
    finally:
        rclpy.shutdown(context=ctx)
    assert summary['violating_robots'] == recorded['violating_robots'] == ['robot2']
    for name, robot in recorded['robots'].items():
        assert summary['robots'][name]['violation_step_indices'] == \
            robot['violation_step_indices'], name
        assert summary['robots'][name]['commands'] == robot['commands'], name


@pytest.mark.untimed
@pytest.mark.xdist_group('example_runs')   # one worker builds the shared lockstep runs
def test_example2_lockstep_no_violation_and_bag_equals_offline(ex2_run):
    """Every node in one process (--single-process)."""
    proc, out, env = ex2_run
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert 'single process' in proc.stdout.splitlines()[0]
    summary = json.loads((out / 'checker_summary.json').read_text())
    assert summary['violating_robots'] == []
    assert all(r['commands'] > 100 * LOCKSTEP_SECONDS - 100 for r in summary['robots'].values())
    assert 'no w_max violation' in proc.stdout
    # progress while it runs (every 10 s of wall time), the truth on the last line
    assert f'lockstep: {LOCKSTEP_SECONDS} s of simulated time' in proc.stdout
    assert 'run_formation: t = ' in proc.stdout and 'violations so far: 0' in proc.stdout
    last = proc.stdout.strip().splitlines()[-1]
    # robot1 and robot2 of the paper's Example 2 pass 0.022 m apart (bodies of the default
    # safety.robot_radius, 0.75 L): a contact the checker names
    assert last == ('run_formation: ok (exit 0); checker: no w_max violation; 1 contact '
                    'episode(s) below 2 r = 0.135 m (closest robot1-robot2 0.022 m at '
                    't = 12.74 s)')
    assert_bag_equals_offline(out / 'bag', EX2, LOCKSTEP_SECONDS)
    assert processes_with_domain(env['ROS_DOMAIN_ID']) == []


@pytest.mark.untimed
@pytest.mark.xdist_group('example_runs')   # one worker builds the shared lockstep runs
def test_analyze_baseline_same_run_within_other_run_outside(ex2_run, ex3_run, tmp_path):
    from formation_control.cli import analyze
    ex2_bag, ex3_bag = ex2_run[1] / 'bag', ex3_run[1] / 'bag'
    out = tmp_path / 'same'
    assert analyze.main([str(ex2_bag), '--config', str(EX2), '--out', str(out), '--no-plots',
                         '--baseline', str(ex2_bag), '--settle', '10']) == 0
    comparison = json.loads((out / 'summary.json').read_text())['comparison']
    assert comparison['within'] and len(comparison['robots']) == 5
    for r in comparison['robots'].values():
        assert r['max_abs_D_difference'] == 0.0
        assert r['samples'] == round(100 * (LOCKSTEP_SECONDS - 10)) + 1
    assert 'Against the baseline' in (out / 'report.md').read_text()
    # Example 2 as the baseline of Example 3: not a run of the same config, refused (exit 2;
    # a baseline outside the band is test_reports.py's)
    with pytest.raises(SystemExit) as exc:
        analyze.main([str(ex3_bag), '--config', str(EX3), '--out', str(tmp_path / 'other'),
                      '--no-plots', '--baseline', str(ex2_bag), '--settle', '10'])
    assert exc.value.code == 2
    assert not (tmp_path / 'other').exists()
    # no --config: the config recorded with the bag gives D and b_D
    assert analyze.main([str(ex2_bag), '--baseline', str(ex2_bag), '--out',
                         str(tmp_path / 'recorded'), '--no-plots', '--settle', '10']) == 0


@pytest.mark.untimed
@pytest.mark.xdist_group('example_runs')   # one worker builds the shared lockstep runs
def test_example2_bag_read_by_two_readers_agrees_with_metadata(ex2_run):
    _, out, _ = ex2_run
    bag = out / 'bag'
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    expected = {t['topic_metadata']['name']: (t['topic_metadata']['type'], t['message_count'])
                for t in meta['topics_with_message_count']}
    assert meta['message_count'] == sum(c for _, c in expected.values())
    with AnyReader([bag]) as reader:
        first = [(c.topic, c.msgtype, t, bytes(raw)) for c, t, raw in reader.messages()]
    second = []
    for name in meta['relative_file_paths']:
        with (bag / name).open('rb') as f:
            for schema, channel, message in make_reader(f, validate_crcs=True) \
                    .iter_messages(log_time_order=True):
                second.append((channel.topic, schema.name, message.log_time,
                               bytes(message.data)))
    for messages in (first, second):
        counts = {}
        for topic, msgtype, _, _ in messages:
            assert expected[topic][0] == msgtype
            counts[topic] = counts.get(topic, 0) + 1
        assert counts == {t: c for t, (_, c) in expected.items() if c}
    key = lambda m: (m[2], m[0], m[3])  # noqa: E731
    assert sorted(first, key=key) == sorted(second, key=key)
    assert len(first) > 30_000


def _recorder_counts(out):
    log = out / 'logs' / 'recorder.log'
    recorder_log = (log if log.exists() else out / 'logs' / 'formation.log').read_text()
    line = [ln for ln in recorder_log.splitlines() if 'bag closed' in ln][-1]
    written = int(line.split(' messages written, ')[0].split()[-1])
    received = int(line.split(' messages written, ')[1].split()[0])
    return written, received


#: Realtime runs of Example 2 [s]: the start transient and settled tracking (b_D by ~5 s).
REALTIME_SECONDS = 7


def _realtime_example2_close_to_offline(env, out, *extra):
    """A REALTIME_SECONDS realtime run of Example 2: no violation, D within 5 cm of the offline
    simulator at the same stamps. Returns analyze's summary, and why the 5 cm were not
    checked: a run short of CPU must still end ok and say so in its last line (a robot below
    0.95 / tau, or more than 10 % of the commands later than one tau after their state); the
    5 cm, measured on a machine that keeps up, are then skipped with that as the reason.
    f057f41's suite failed here beside two busy processes, D 5.9-6.7 cm off at 98 Hz: the
    leader held its first pose back 20-110 ms to build its reference path. Since, D is
    0.5-0.8 cm off, busy or not."""
    proc = run_script(env, EX2, out, '--duration', str(REALTIME_SECONDS), '--no-plots', *extra)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    report = json.loads((out / 'report' / 'summary.json').read_text())
    assert report['violating_robots'] == []       # the clip: whatever the rate
    checker = json.loads((out / 'checker_summary.json').read_text())
    rates = {n: r['state_rate'] for n, r in checker['robots'].items()}
    assert all(isinstance(rate, float) for rate in rates.values()), rates
    assert all(r['timed_commands'] > 0 for r in checker['robots'].values()), checker['robots']
    short = rate_part(checker) + late_part(checker)
    if short:
        assert all(part in proc.stdout.splitlines()[-1] for part in short), proc.stdout
        return report, f'the run was short of CPU ({short[0]}): the machine is busy'
    deviations = {n: r['max_D_deviation_from_offline'] for n, r in report['robots'].items()
                  if n != 'leader'}
    print('realtime formation error deviation from offline [m]:', deviations)
    assert max(deviations.values()) < 0.05, deviations
    return report, ''


def test_realtime_example2_single_process_close_to_offline(domain_env, tmp_path):
    """The formation error within 5 cm of the offline simulator at the same stamps, with
    every node in one process."""
    env = domain_env()
    out = tmp_path / 'rt1'
    _, slow = _realtime_example2_close_to_offline(env, out, '--single-process')
    written, received = _recorder_counts(out)
    assert written == received > (0 if slow else 1250 * REALTIME_SECONDS)
    assert processes_with_domain(env['ROS_DOMAIN_ID']) == []
    if slow:
        pytest.skip(slow)


def test_realtime_example2_process_per_node_close_to_offline(domain_env, tmp_path):
    """13 processes on 2 cores. With rclpy's Python executor they saturated the CPU (55-85 Hz,
    the heading loop oscillated, D 0.1-1.9 m off the simulator); with the events executor
    they keep 100 Hz (D 0.4-0.8 cm off, the leader's first pose on time)."""
    env = domain_env()
    out = tmp_path / 'rt'
    report, slow = _realtime_example2_close_to_offline(env, out)
    assert all(r['samples'] > (0 if slow else 500) for r in report['robots'].values())
    written, received = _recorder_counts(out)
    assert written == received > (0 if slow else 750 * REALTIME_SECONDS)
    for log in (out / 'logs').glob('*.log'):
        assert 'Traceback' not in log.read_text(), log.name
    assert processes_with_domain(env['ROS_DOMAIN_ID']) == []
    if slow:
        pytest.skip(slow)


def _terminal_signals():
    """SIGINT as a terminal gives it: a test runner started in the background inherits
    SIGINT ignored, and bash cannot trap a signal that was ignored when it started."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.untimed      # what it asserts (exit 130, every node gone, the bag closed) needs no
def test_ctrl_c_stops_every_node_and_closes_the_bag(domain_env, tmp_path):    # cores of its own
    env = domain_env()
    out = tmp_path / 'int'
    proc = subprocess.Popen([str(SCRIPT), str(EX2), '--out', str(out), '--duration', '300',
                             '--no-analyze'], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, start_new_session=True,
                            preexec_fn=_terminal_signals)
    started = out / 'logs' / 'leader_started.json'       # the leader writes it at t = 0
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not started.exists():
        time.sleep(0.2)
    assert json.loads(started.read_text())['time_mode'] == 'realtime'
    time.sleep(3.0)
    os.killpg(proc.pid, signal.SIGINT)            # what Ctrl-C in the terminal does
    output, _ = proc.communicate(timeout=60)
    assert proc.returncode == 130, output
    assert 'interrupted' in output and 'did not stop' not in output
    assert processes_with_domain(env['ROS_DOMAIN_ID']) == []
    meta = yaml.safe_load((out / 'bag' / 'metadata.yaml').read_text())
    assert meta['rosbag2_bagfile_information']['message_count'] > 1000
    assert json.loads((out / 'checker_summary.json').read_text())['violating_robots'] == []
    for log in (out / 'logs').glob('*.log'):
        assert 'Traceback' not in log.read_text(), log.name


@pytest.mark.untimed
def test_ground_station_and_robot_processes_lockstep_equals_offline(domain_env, tmp_path):
    """--processes 2: leader, checker, recorder in one process, the followers dealt to two
    robot processes (formation host_*), as on separate machines; nothing changes the run."""
    env = domain_env()
    out = tmp_path / 'split'
    proc = run_script(env, EX2, out, '--lockstep', '--duration', '5', '--processes', '2',
                      '--no-analyze', '-p', 'joint_states_every:=5')
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert '2 robot processes: [robot1,robot3,robot5] [robot2,robot4]' in proc.stdout
    assert sorted(p.name for p in (out / 'logs').glob('*.log')) == [
        'formation.log', 'robots1.log', 'robots2.log']
    assert_bag_equals_offline(out / 'bag', EX2, 5.0)
    counts = {t['topic_metadata']['name']: t['message_count'] for t in yaml.safe_load(
        (out / 'bag' / 'metadata.yaml').read_text())['rosbag2_bagfile_information'][
            'topics_with_message_count']}
    assert counts['/robot1/odom'] >= 501 and 100 <= counts['/robot1/joint_states'] <= 110
    assert processes_with_domain(env['ROS_DOMAIN_ID']) == []
