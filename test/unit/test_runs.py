"""The run scripts' Python side (formation_control.runs): arguments, the processes of each
layout, the shell plan, the domain lease, progress and the verdict, without starting a node."""
import json
import subprocess
from pathlib import Path

import pytest

from formation_control.core.time_mode import LOCKSTEP, REALTIME
from formation_control.runs import domain_lease, netns
from formation_control.runs.domain_lease import acquire, LeaseError
from formation_control.runs.plan import deal, plan_launches, run_info, RunPlan, yaml_str
from formation_control.runs.progress import progress_line
from formation_control.runs.request import parse, RequestError, wall_timeout
from formation_control.runs.shell import assignments, plan_variables
from formation_control.runs.verdict import bag_problems, finish, last_line, RunEnd

ROOT = Path(__file__).resolve().parents[2]
EX2 = str(ROOT / 'config' / 'example2_pentagon.yaml')
FOLLOWERS = ('r1', 'alpha', 'tb_3')


def test_arguments_as_the_script_takes_them():
    r = parse([EX2, '--lockstep', '--duration', '4', '-p', 'tf_every:=2', '--foxglove',
               '--no-record'], ROOT)
    assert r.mode is LOCKSTEP and r.duration == 4.0 and r.duration_text == '4'
    assert r.overrides == ['tf_every:=2'] and r.foxglove == 8765 and not r.record
    assert parse(['--foxglove', '9000', EX2], ROOT).foxglove == 9000
    assert parse([], ROOT).config.name == 'example2_pentagon.yaml'       # Example 2
    assert parse([EX2], ROOT).mode is REALTIME
    assert parse([EX2, '--processes', '2'], ROOT).single           # a ground station + robots
    assert wall_timeout(parse([EX2], ROOT), 20.0) == 400
    assert wall_timeout(parse([EX2, '--timeout', '7.2'], ROOT), 20.0) == 8


@pytest.mark.parametrize('args, words', [
    (['--duration', 'abc'], "--duration 'abc': must be a number of seconds > 0"),
    (['--duration', 'inf'], '--duration'), (['--timeout', '-1'], '--timeout'),
    (['--executor', 'fast'], 'must be events, single or multi'),
    (['--processes', 'two'], 'a number of robot processes'),
    (['--foxglove', '70000'], 'a port number'),
    (['-p', 'cmd_vel_timout:=1'], 'did you mean cmd_vel_timeout'),
    (['-p', 'tf_every'], 'needs NAME:=VALUE'), (['--bogus'], 'unknown option --bogus'),
    (['--duration'], '--duration needs seconds'), (['/no/such.yaml'], 'not found'),
])
def test_every_bad_argument_is_one_line(args, words):
    argv = args if args[0].startswith('/') else [EX2] + args
    with pytest.raises(RequestError) as caught:
        parse(argv, ROOT)
    assert words in str(caught.value) and '\n' not in str(caught.value)
    assert str(caught.value).startswith('run_formation.sh: ')


def _plan(args, followers=FOLLOWERS, out=Path('/o d/run')):
    plan = RunPlan(parse([EX2] + args, ROOT), followers, 4.0, '4', 120, out)
    plan_launches(plan, run_info(plan, 'abc123', '2026-12-16T00:00:00Z', '215'))
    return plan


def test_one_process_per_node_starts_every_node_and_the_leader_last():
    plan = _plan(['--lockstep'])
    names = [launch.name for launch in plan.launches]
    assert names == ['checker', 'recorder', 'r1.robot_sim', 'r1.follower_controller',
                     'alpha.robot_sim', 'alpha.follower_controller', 'tb_3.robot_sim',
                     'tb_3.follower_controller', 'lockstep_clock', 'virtual_leader']
    assert plan.leader == 'virtual_leader'
    clock = plan.launches[-2].arguments
    assert 'run_duration:=4' in clock and 'wait_for_nodes:=[checker, recorder]' in clock
    sim = plan.launches[2].arguments
    assert sim[:2] == ('--params-file', EX2) and 'time_mode:=lockstep' in sim
    assert 'use_sim_time:=true' in sim and sim[-2:] == ('-r', '__ns:=/r1')
    info = json.loads(next(a for a in plan.launches[1].arguments
                           if a.startswith('run_info:='))[len("run_info:='"):-1])
    assert info['followers'] == 'r1,alpha,tb_3' and info['duration'] == '4'


def test_realtime_has_no_clock_and_the_leader_waits_for_the_graph():
    plan = _plan(['--no-record', '--foxglove', '9001'])
    names = [launch.name for launch in plan.launches]
    assert 'lockstep_clock' not in names and 'recorder' not in names
    assert names[-2:] == ['virtual_leader', 'foxglove_bridge'] and plan.leader == 'virtual_leader'
    leader = plan.launches[-2].arguments
    assert 'wait_for_graph:=true' in leader and 'wait_for_nodes:=[checker]' in leader
    assert 'use_sim_time:=true' not in leader


def test_processes_deal_the_followers_to_robot_processes_and_a_ground_station():
    assert deal(('a', 'b', 'c', 'd', 'e'), 2) == ['a,c,e', 'b,d']
    assert deal(('a',), 3) == ['a']
    plan = _plan(['--processes', '2'])
    assert [launch.name for launch in plan.launches] == ['robots1', 'robots2', 'formation']
    assert 'host_followers:=r1,tb_3' in plan.launches[0].arguments
    assert 'host_followers:=none' in plan.launches[-1].arguments
    assert plan.layout == 'ground station + 2 robot processes' and plan.leader == 'formation'
    assert plan.log('checker') == Path('/o d/run/logs/formation.log')


def test_the_shell_plan_reads_back_every_value_as_given(tmp_path):
    """Paths with spaces, quotes, '$' and '#' reach the nodes as they are: nothing is pasted
    into code."""
    out = tmp_path / "run #1 $HOME 'a' \"b\""
    plan = _plan(['--lockstep'], out=out)
    text = assignments(plan_variables(plan))
    script = text + 'declare -n a=LAUNCH_ARGS_1; printf "%s\\n" "$OUT" "${a[@]}" "$STEPPED"'
    got = subprocess.run(['bash', '-c', script], capture_output=True, text=True,
                         check=True).stdout.split('\n')[:-1]
    assert got == [str(out), *plan.launches[1].arguments, '1']
    assert yaml_str("it's") == "'it''s'"


def test_progress_lines(tmp_path):
    clock, checker = tmp_path / 'clock.log', tmp_path / 'checker.log'
    assert 'waiting for every node' in progress_line(True, '20', 5, clock, checker)
    clock.write_text('[INFO] progress: t = 5.0 s\n[INFO] progress: t = 12.5 s\n')
    checker.write_text('robot2: |omega_cmd| = 11.6 rad/s > w_max 11.5\n' * 2)
    assert progress_line(True, '20', 5, clock, checker) == (
        'run_formation: t = 12.5 / 20 s (real-time factor 2.5), violations so far: 2')
    final = progress_line(True, '20', 5, clock, checker, final=True)
    assert 't = 20 / 20 s (real-time factor 4.0)' in final
    assert 't = 7.0 / 20 s (real-time factor 1.0)' in progress_line(False, '20', 7, clock, checker)


def _metadata(counts):
    return {'rosbag2_bagfile_information': {'topics_with_message_count': [
        {'topic_metadata': {'name': t}, 'message_count': n} for t, n in counts.items()]}}


def test_the_bag_must_hold_every_robots_state_and_commands():
    full = {'/formation/leader_pose': 5, '/formation/leader/odom': 5, '/a/odom': 5,
            '/a/cmd_vel': 5}
    assert bag_problems(_metadata(full), ['a'], {}, True) == ('', '')
    missing, _ = bag_problems(_metadata({**full, '/a/cmd_vel': 0}), ['a'], {}, True)
    assert '/a/cmd_vel' in missing and 'never matched' in missing
    robots = {'a': {'commands': 7}}
    assert bag_problems(_metadata(full), ['a'], robots, True) == (
        '', '2 commands missing from the bag (a: 2)')
    assert bag_problems(_metadata(full), ['a'], robots, False) == ('', '')   # realtime


def test_the_last_line_tells_the_truth():
    assert last_line(0, [], 'no w_max violation', '') == (
        'run_formation: ok (exit 0); checker: no w_max violation')
    assert last_line(130, [], '', '') == 'run_formation: interrupted (exit 130)'
    assert last_line(1, ['a died', 'b'], '', '') == (
        'run_formation: FAILED (exit 1): a died (and 1 more above)')


def test_a_node_that_failed_is_named_with_its_cause(tmp_path, capsys):
    (tmp_path / 'logs').mkdir()
    (tmp_path / 'logs' / 'robot1.robot_sim.log').write_text(
        'robot_sim: invalid parameter: cmd_vel_timeout = -1: must be in [0, 3600] s\n')
    end = RunEnd(tmp_path, True, ['robot1'], record=False, analyze=False, interrupted=False,
                 exit_codes={'checker': 0, 'robot1.robot_sim': 2, 'recorder': 143,
                             'virtual_leader': 14})
    assert finish(end) == 1
    out, err = capsys.readouterr()
    assert ('robot1.robot_sim exited with status 2: robot_sim: invalid parameter: '
            'cmd_vel_timeout = -1') in err
    assert 'virtual_leader hung in rclpy' in err and 'recorder' not in err
    assert 'no checker summary was written' in err
    assert out.strip().splitlines()[-1].startswith(
        'run_formation: FAILED (exit 1): robot1.robot_sim exited with status 2')


def _probe(busy):
    return lambda domain, any_node: (3, f'/virtual_leader on {domain}') if domain in busy \
        else (0, '')


def test_the_lease_takes_the_first_free_domain_and_holds_it(tmp_path):
    domain, held = acquire('prog', None, tmp_path, _probe({215}), candidates=(215, 216, 217))
    assert domain == 216                           # 215 has nodes on it
    again, other = acquire('prog', None, tmp_path, _probe(set()), candidates=(215, 216, 217))
    assert again == 215                            # 216 is held by the first lease
    held.close()
    other.close()


@pytest.mark.parametrize('given, busy, words, status', [
    ('abc', set(), "ROS_DOMAIN_ID 'abc': must be a number in 0..232", 2),
    ('233', set(), 'must be a number in 0..232', 2),
    ('7', {7}, 'another formation is running on ROS_DOMAIN_ID=7 (/virtual_leader on 7)', 2),
])
def test_a_given_domain_is_refused_when_a_formation_is_on_it(tmp_path, given, busy, words,
                                                             status):
    with pytest.raises(LeaseError) as caught:
        acquire('prog', given, tmp_path, _probe(busy))
    assert words in str(caught.value) and caught.value.status == status


def test_a_given_domain_another_run_holds_is_refused(tmp_path):
    _, held = acquire('prog', '9', tmp_path, _probe(set()))
    with pytest.raises(LeaseError, match='another formation_control run is using '
                                         'ROS_DOMAIN_ID=9'):
        acquire('prog', '9', tmp_path, _probe(set()))
    held.close()
    acquire('prog', '9', tmp_path, _probe(set()))[1].close()     # released: free again
    assert domain_lease.CANDIDATES[0] == 215 and len(domain_lease.CANDIDATES) == 232


def test_netns_helpers():
    assert netns.probability('0.1') == 0.1 and netns.probability('0') == 0.0
    for bad in ('1', '-0.1', 'nan', 'x'):
        with pytest.raises(ValueError):
            netns.probability(bad)
    assert netns.dropped_line('h1', '5', '50') == 'h1: dropped 5 of 50 incoming packets (10.0 %)'
    assert netns.dropped_line('h1', '', '') == 'h1: dropped 0 of 0 incoming packets (0.0 %)'
    assert netns.dropped_line('h1', '5', '') == ('h1: dropped 5 incoming packets (the count of '
                                                 'those that arrived says 0: no share)')
    checker = {'robots': {'leader': {'commands': 3}, 'a': {'commands': 3}},
               'violating_robots': []}
    report = {'robots': {'leader': {'commands': 3}},
              'comparison': {'factor': 2.0, 'within': True, 'robots': {'a': {
                  'judged': True, 'max_abs_D_difference': 0.01, 'settle_time': 3.0,
                  'limit': 0.9, 'within': True}}}}
    ok, lines = netns.run_verdict(checker, report, ['a'], 'lossy')
    assert not ok and lines[0] == 'netns_formation: [lossy] the recorder did not see a'
    assert lines[-1].endswith('(limit 0.9000 m = 2 b_D): ok')


def test_no_plots_reaches_analyze(tmp_path, monkeypatch):
    """--no-plots: the script's ANALYZE is 2 and the verdict runs analyze --no-plots."""
    from formation_control.runs import commands, verdict
    assert parse([EX2, '--no-plots'], ROOT).plots is False
    assert plan_variables(_plan(['--no-plots']))['ANALYZE'] == 2
    assert plan_variables(_plan([]))['ANALYZE'] == 1
    assert plan_variables(_plan(['--no-analyze']))['ANALYZE'] == 0
    (tmp_path / 'bag').mkdir()
    (tmp_path / 'logs').mkdir()
    calls = []
    monkeypatch.setattr(verdict.subprocess, 'run', lambda argv, **_: calls.append(argv) or
                        subprocess.CompletedProcess(argv, 0))
    monkeypatch.setattr(verdict, 'finish', verdict.report_verdict)
    commands.finish([str(tmp_path), '1', 'robot1', '1', '2', '0'])
    assert calls and calls[0][-1] == '--no-plots'


@pytest.mark.parametrize('args, words', [
    (['-p', 'controller.eta_v:=nan'], 'controller.eta_v'),
    (['--duration', '1e12'], 'duration'),
    (['-p', 'markers_every:=-5'], 'markers_every:=-5: must be in [0, 100000]'),
    (['-p', 'time_mode:=warp'], 'must be one of realtime, lockstep'),
    (['-p', 'qos_deadline:='], 'has no value'),
    (['-p', 'safety.enabled:='], 'has no value'),
])
def test_the_run_plan_refuses_what_a_node_would_refuse(args, words):
    """run_formation.sh validates the config with its -p and --duration, and every node
    option, as the nodes will, before anything starts: exit 2, one line."""
    import subprocess
    import sys
    root = Path(__file__).resolve().parents[2]
    proc = subprocess.run([sys.executable, '-m', 'formation_control.runs', 'plan', '--check',
                           str(root), *args], capture_output=True, text=True, timeout=60,
                          cwd=root)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0], lines


def test_the_run_plan_takes_every_number_form_a_config_takes():
    import subprocess
    import sys
    root = Path(__file__).resolve().parents[2]
    proc = subprocess.run([sys.executable, '-m', 'formation_control.runs', 'plan', '--check',
                           str(root), '-p', 'controller.eta_v:=1e1', '-p', 'qos_deadline:=0.0'],
                          capture_output=True, text=True, timeout=60, cwd=root)
    assert proc.returncode == 0, proc.stderr
