"""Configs, overrides, durations and bag metadata as a careless or hostile user gives them:
bounded before parsing, one line and exit 2, never a traceback or a hang (issue 22)."""
import os
import time
from pathlib import Path

import pytest
import yaml

from bag_helpers import run_in_process, small_command_bag
from formation_control.analysis.recorded_limits import _omega_max_from_diagnostics
from formation_control.bag.reader import BagReadError, DiagnosticSample, read_bag, read_raw
from formation_control.bag.writer import BagWriter

ROOT = Path(__file__).resolve().parents[2]
EX2 = ROOT / 'config' / 'example2_pentagon.yaml'
TOOLS = {'check_formation': [], 'simulate': ['--duration', '0.1'], 'analyze': None}


def _run(tool, *args, timeout=60):
    """The tool run in this process, and the CPU seconds it took (not wall time: a busy
    machine must not fail a bound on the work)."""
    start = time.process_time()
    proc = run_in_process(tool, *args)
    return proc, time.process_time() - start


def _one_line(proc, *words):
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert 'Traceback' not in proc.stderr, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, lines
    for word in words:
        assert word in lines[0], lines[0]
    assert len(lines[0]) < 600, len(lines[0])
    return lines[0]


def _config(tmp_path, edit, name='c.yaml', flow=False):
    tree = yaml.safe_load(EX2.read_text())
    edit(tree['/**']['ros__parameters'])
    path = tmp_path / name
    path.write_text(yaml.safe_dump(tree, sort_keys=False, width=1 << 30,
                                   default_flow_style=True if flow else False))
    return path


def _deep(tmp_path, depth=1000):
    """A params file whose value is a list nested ``depth`` deep."""
    path = tmp_path / 'deep.yaml'
    path.write_text(EX2.read_text() + '    extra: ' + '[' * depth + ']' * depth + '\n')
    return path


def _deep_mapping(tmp_path, depth=1000):
    path = tmp_path / 'deep_map.yaml'
    lines = ['/**:', '  ros__parameters:'] + [' ' * (4 + i) + f'k{i}:' for i in range(depth)]
    path.write_text('\n'.join(lines) + ' 1\n')
    return path


@pytest.mark.parametrize('tool', ['check_formation', 'simulate'])
@pytest.mark.parametrize('make', [_deep, _deep_mapping])
def test_a_config_nested_1000_deep_is_one_line(tmp_path, tool, make):
    proc, _ = _run(tool, make(tmp_path), *TOOLS[tool])
    _one_line(proc, 'CONFIG')


def test_analyze_with_a_deep_config_is_one_line(tmp_path):
    bag = tmp_path / 'bag'
    small_command_bag(bag, 10)
    proc, _ = _run('analyze', bag, '--config', _deep(tmp_path), '--out', tmp_path / 'r')
    _one_line(proc)


def test_an_override_nested_1000_deep_is_one_line(tmp_path):
    proc, _ = _run('simulate', EX2, '--duration', '0.1', '-p',
                   'formation.radius:=' + '[' * 1000 + ']' * 1000)
    _one_line(proc, 'formation.radius')


def test_a_config_over_the_size_bound_is_refused_at_once(tmp_path):
    """The bound refuses a 50 MB config as fast as this 1.5 MB one: before YAML parsing."""
    path = tmp_path / 'big.yaml'
    path.write_text(EX2.read_text() + '    junk: [' + '1, ' * 500_000 + '1]\n')
    for tool in ('check_formation', 'simulate'):
        proc, seconds = _run(tool, path, *TOOLS[tool])
        _one_line(proc, 'larger than 1024 KiB')
        assert seconds < 10, seconds


@pytest.mark.parametrize('what', ['dev zero', 'fifo', 'directory'])
def test_a_config_that_is_not_a_file_says_so(tmp_path, what):
    path = {'dev zero': Path('/dev/zero'), 'directory': tmp_path}.get(what, tmp_path / 'fifo')
    if what == 'fifo':
        os.mkfifo(path)
    proc, _ = _run('check_formation', path, timeout=20)
    _one_line(proc, 'is not a regular file')


def test_100_000_waypoints_are_refused_quickly_and_10_000_are_checked_in_linear_time(tmp_path):
    many = _config(tmp_path, lambda p: p['trajectory'].update(
        type='waypoints', speed=1.0, waypoints=[1] * 200_000), flow=True)
    proc, seconds = _run('check_formation', many)
    _one_line(proc, 'at most 10000 points')
    assert seconds < 10, seconds
    from formation_control.core.config.parser import _collinear
    points = [(float(i), 2.0 * i) for i in range(10_000)]
    start = time.process_time()
    assert _collinear(points) and not _collinear(points + [(0.0, 1.0)])
    assert time.process_time() - start < 1.0


def test_a_huge_value_is_shortened_in_its_message(tmp_path):
    small = _config(tmp_path, lambda p: p['trajectory'].update(type='y' * 100_000), 's.yaml')
    proc, _ = _run('check_formation', small)
    line = _one_line(proc, 'trajectory.type', '100002 characters')
    assert len(line) < 400


@pytest.mark.parametrize('args, words', [
    (['simulate', EX2, '--duration', '1e308'], 'sample periods'),
    (['simulate', EX2, '--duration', '1e-300'], 'shorter than one sample time'),
    (['check_formation', EX2, '--simulate', '1e308'], 'sample periods'),
])
def test_durations_beyond_the_step_limit_are_one_line(args, words):
    proc, _ = _run(*args)
    _one_line(proc, words)


def test_simulate_minus_one_is_refused_not_the_configs_duration():
    proc, _ = _run('check_formation', EX2, '--simulate', '-1')
    assert proc.returncode == 2 and 'seconds > 0' in proc.stderr
    assert 'Traceback' not in proc.stderr


def test_metadata_nested_deep_or_pointing_outside_the_bag_is_refused(tmp_path):
    bag = tmp_path / 'bag'
    small_command_bag(bag, 10)
    meta = bag / 'metadata.yaml'
    info = yaml.safe_load(meta.read_text())
    info['rosbag2_bagfile_information']['relative_file_paths'] = ['../../../../etc/passwd']
    meta.write_text(yaml.safe_dump(info))
    with pytest.raises(BagReadError, match='outside the bag directory'):
        read_raw(bag)
    meta.write_text('rosbag2_bagfile_information: ' + '[' * 1000 + ']' * 1000 + '\n')
    with pytest.raises(BagReadError, match='not rosbag2 metadata'):
        read_raw(bag)
    proc, _ = _run('analyze', bag, '--out', tmp_path / 'r')
    _one_line(proc, 'not rosbag2 metadata')


def test_w_max_from_diagnostics_passes_over_garbage():
    def sample(value):
        return DiagnosticSample(0.0, 'checker: x', 0, '', {'omega_max': value})

    class FakeBag:
        robots = {'x': None}
        diagnostics = [sample(v) for v in ('nan', '-1', 'inf', 'abc', '1e308', '11.5')]
    assert _omega_max_from_diagnostics(FakeBag()) == 11.5
    FakeBag.diagnostics = FakeBag.diagnostics[:5]
    assert _omega_max_from_diagnostics(FakeBag()) is None


def test_a_robot_named_leader_does_not_merge_into_the_virtual_leader(tmp_path):
    from messages import odometry_cdr
    writer = BagWriter(tmp_path / 'bag', compression='none', chunk_size=1 << 16)
    writer.add_topic('/leader/odom', 'nav_msgs/msg/Odometry')
    writer.add_topic('/formation/leader/odom', 'nav_msgs/msg/Odometry')
    for k in range(5):
        writer.write('/leader/odom', k, odometry_cdr(k * 10_000_000, x=100.0))
        writer.write('/formation/leader/odom', k, odometry_cdr(k * 10_000_000, x=1.0))
    writer.close()
    bag = read_bag(tmp_path / 'bag')
    assert bag.robots['leader'].x.tolist() == [1.0] * 5
    assert 'may not be named leader' in next(iter(bag.refused['/leader/odom']))


BOMB = ('a: &a ["x", "x", "x", "x", "x", "x", "x", "x", "x"]\n'
        + ''.join(f'{chr(98 + i)}: &{chr(98 + i)} [*{chr(97 + i)}, *{chr(97 + i)}, '
                  f'*{chr(97 + i)}, *{chr(97 + i)}, *{chr(97 + i)}, *{chr(97 + i)}, '
                  f'*{chr(97 + i)}, *{chr(97 + i)}, *{chr(97 + i)}]\n' for i in range(8)))


@pytest.mark.parametrize('tool', ['check_formation', 'simulate'])
def test_a_yaml_alias_bomb_is_refused_before_it_expands(tmp_path, tool):
    """A kilobyte of 'billion laughs' (9^9 strings once expanded) in a config: one line, in
    a fraction of a second of CPU, no memory to speak of."""
    path = tmp_path / 'bomb.yaml'
    path.write_text(EX2.read_text() + ''.join('    ' + line + '\n'
                                              for line in BOMB.splitlines()))
    assert len(path.read_bytes()) < 4096
    proc, seconds = _run(tool, path, *TOOLS[tool])
    _one_line(proc, 'alias')
    assert seconds < 2.0, seconds


def test_a_key_given_twice_is_refused_naming_both_lines(tmp_path):
    text = EX2.read_text().replace('      eta_v: 10.0\n', '      eta_v: 10.0\n      eta_v: 2.0\n')
    path = tmp_path / 'twice.yaml'
    path.write_text(text)
    proc, _ = _run('check_formation', path)
    line = _one_line(proc, "key 'eta_v' is given twice")
    first = text.splitlines().index('      eta_v: 10.0') + 1
    assert f'on line {first} and on line {first + 1}' in line
    section = tmp_path / 'sections.yaml'
    section.write_text(EX2.read_text() + '    controller:\n      eta_v: 2.0\n')
    _one_line(_run('check_formation', section)[0], "key 'controller' is given twice")
    dotted = tmp_path / 'dotted.yaml'
    dotted.write_text(EX2.read_text() + '    controller.eta_v: 2.0\n')
    _one_line(_run('check_formation', dotted)[0], 'controller.eta_v', 'given twice')


def test_an_empty_override_is_refused_and_every_number_form_is_taken():
    proc, _ = _run('check_formation', EX2, '-p', 'safety.enabled:=')
    _one_line(proc, 'safety.enabled', 'has no value')
    proc, _ = _run('check_formation', EX2, '-p', 'controller.eta_v:=~')
    _one_line(proc, 'controller.eta_v', 'null')
    for form in ('1e1', '10', '10.0', '1.0e+1', '1E1'):
        proc, _ = _run('check_formation', EX2, '--json', '-p', f'controller.eta_v:={form}')
        assert proc.returncode == 0, (form, proc.stderr)
    proc, _ = _run('check_formation', EX2, '-p', 'controller.eta_v:=&a 3')
    assert proc.returncode == 0                    # an anchor alone expands nothing
    proc, _ = _run('check_formation', EX2, '-p', 'formation.angles:=[*a]')
    _one_line(proc, 'formation.angles', 'alias')


def test_bag_metadata_with_an_alias_bomb_is_refused(tmp_path):
    small_command_bag(tmp_path / 'bag', 10)
    meta = tmp_path / 'bag' / 'metadata.yaml'
    meta.write_text(BOMB + meta.read_text())
    with pytest.raises(BagReadError, match='alias'):
        read_raw(tmp_path / 'bag')


def test_w_max_is_not_judged_without_a_config_or_against_a_foreign_status():
    """No config and no checker status: 'cannot be judged', not 'no violation'; a foreign
    status beside the checker's (another name, or a value that disagrees) leaves it
    unjudged and is counted."""
    from formation_control.analysis.recorded_limits import omega_max_known

    class FakeBag:
        robots = {'robot1': None, 'robot2': None}
        diagnostics = []
    value, why = omega_max_known(FakeBag())
    assert value is None and 'cannot be judged' in why

    def sample(name, value):
        return DiagnosticSample(0.0, name, 0, '', {'omega_max': value})
    FakeBag.diagnostics = [sample('checker: robot1', '11.5'), sample('spoof', '1e308'),
                           sample('checker: robot9', '11.5'),        # no robot of the bag
                           sample('checker: robot2', '1e308')]       # no config could say it
    value, why = omega_max_known(FakeBag())
    assert value == 11.5 and '3 other /diagnostics statuses' in why
    FakeBag.diagnostics.append(sample('checker: robot2', '12'))
    value, why = omega_max_known(FakeBag())
    assert value is None and 'different w_max (11.5, 12 rad/s)' in why


def test_analyze_without_a_config_does_not_say_no_violation(tmp_path):
    """Commands of 1e5 rad/s, no config, no diagnostics: the report and the result line say
    that w_max was not judged."""
    small_command_bag(tmp_path / 'bag', 50)
    proc, _ = _run('analyze', tmp_path / 'bag', '--out', tmp_path / 'r', '--no-plots')
    assert proc.returncode == 0, proc.stderr
    assert 'w_max violations: not judged' in proc.stdout
    report = (tmp_path / 'r' / 'report.md').read_text()
    assert 'w_max not judged' in report and 'no follower exceeds w_max' not in report


@pytest.mark.parametrize('tool, args', [
    ('check_formation', ['{long}']),
    ('simulate', [EX2, '--duration', '0.1', '--out', '{long}']),
    ('analyze', ['{long}']),
    ('sweep', [EX2, '--vary', 'controller.eta_v=1..2', '--samples', '1', '--out', '{long}']),
    ('foxglove_layout', [EX2, '--out', '{long}']),
])
def test_a_path_of_5000_characters_is_one_line(tool, args):
    long = '/tmp/' + 'x' * 5000
    proc, _ = _run(tool, *[long if a == '{long}' else a for a in args])
    _one_line(proc, 'longer than')


@pytest.mark.parametrize('target', ['directory', 'fifo'])
def test_an_output_file_that_is_not_a_file_is_refused_before_the_simulation(tmp_path, target):
    out = tmp_path / 'out'
    out.mkdir()
    if target == 'directory':
        (out / 'summary.json').mkdir()
    else:
        os.mkfifo(out / 'summary.json')
    proc, seconds = _run('simulate', EX2, '--duration', '50', '--out', out)
    _one_line(proc, 'summary.json exists there and is not a regular file')
    assert seconds < 2.0                            # before 5000 steps of simulation
    proc, _ = _run('simulate', EX2, '--duration', '0.1', '--out', '/proc/formation')
    _one_line(proc, 'cannot be written')


GOALS = ROOT / 'config' / 'goals_pentagon.yaml'


@pytest.mark.parametrize('edit, key', [
    (lambda p: p['trajectory'].update(goals=[1e6, 0.0]), 'trajectory.goals'),
    (lambda p: p['trajectory'].update(period=1e12), 'trajectory.period'),
])
def test_a_lap_too_long_to_check_is_refused_before_it_is_sampled(tmp_path, edit, key):
    """A goal 1e6 m away (inside the documented +-1e6 m) asked for 3e8 lap samples (10-15 GB);
    an ellipse of period 1e12 s for 1e14: one line, in seconds of CPU."""
    base = GOALS if key == 'trajectory.goals' else EX2
    tree = yaml.safe_load(base.read_text())
    edit(tree['/**']['ros__parameters'])
    path = tmp_path / 'long.yaml'
    path.write_text(yaml.safe_dump(tree, sort_keys=False))
    proc, seconds = _run('check_formation', path)
    _one_line(proc, key, 'sample times of 0.01 s', 'at most 2e+06')
    assert seconds < 15.0, seconds


@pytest.mark.parametrize('key, value, words', [
    ('controller.eta_v', None, ['controller.eta_v', 'has no value']),
    ('formation.followers', None, ['formation.followers', 'has no value']),
    ('robot.wheel_radius', 10 ** 401, ['robot.wheel_radius', 'must be finite']),
    ('trajectory.period', 10 ** 401, ['trajectory.period']),
])
def test_a_key_without_a_value_or_beyond_a_double_is_one_line(tmp_path, key, value, words):
    """``key:`` in a file silently meant the default (followers robot1..5, whatever the file
    said before); a 401-digit integer raised OverflowError in every config tool."""
    section, name = key.split('.')
    path = _config(tmp_path, lambda p: p[section].update({name: value}))
    for tool in ('check_formation', 'simulate'):
        _one_line(_run(tool, path, *TOOLS[tool])[0], *words)


def test_simulate_of_many_followers_leaves_the_pairs_out_and_says_so(tmp_path):
    """2 000 followers were 2e6 pairs in summary.json: 85 s and 4 GB for 0.5 s simulated."""
    import json
    import math
    count = 300

    def ring(p):
        p['formation'].update(
            followers=[f'r{i}' for i in range(count)], radius=count / 5.0,
            angles=[2 * math.pi * i / count for i in range(count)],
            initial_poses=[v for i in range(count) for v in (
                10 + count / 5.0 * math.cos(2 * math.pi * i / count),
                count / 5.0 * math.sin(2 * math.pi * i / count), 0.0)])
    proc, seconds = _run('simulate', _config(tmp_path, ring), '--duration', '0.2',
                         '--out', tmp_path / 'o')
    assert proc.returncode == 0, proc.stderr
    assert '300 followers: the separation of every pair is left out' in proc.stdout
    assert '301 robots: 301 held' in proc.stdout
    summary = json.loads((tmp_path / 'o' / 'summary.json').read_text())
    assert summary['separation'] == {'left_out': '300 followers: the separation of every '
                                     'pair is left out (at most 200 followers)'}
    assert seconds < 30.0


@pytest.mark.parametrize('out', ['/proc/formation.json', '/sys/kernel/x.json', '{tmp}',
                                 '{tmp}/missing/x.json'])
def test_foxglove_layout_refuses_an_output_it_cannot_write_before_any_work(tmp_path, out):
    proc, _ = _run('foxglove_layout', EX2, '--out', out.format(tmp=tmp_path))
    _one_line(proc, '--out')


def test_a_spline_lap_is_solved_in_blocks_with_the_same_bits():
    """The chord parameter of 200 000 samples, in blocks (a 1.3e6-sample lap of 10 000
    waypoints took 1.1 GB at once), equals the one-shot solve bit for bit."""
    import numpy as np
    from formation_control.core.reference import trajectory
    points = np.array([[10 * np.cos(a), 6 * np.sin(a)] for a in np.linspace(0, 6.2, 40)])
    spline = trajectory.WaypointSpline(points, 0.3)
    t = np.linspace(0.0, spline.period, 200_000)
    blocked = spline._param(t).copy()
    assert spline._param(t) is spline._param(t)                   # the last answer is kept
    whole = spline._param_block(t)
    np.testing.assert_array_equal(blocked, whole)


@pytest.mark.parametrize('name', ['loop.mcap', 'a\x00b.mcap'])
def test_metadata_listing_a_symlink_loop_or_a_nul_is_one_line(tmp_path, name):
    """Both raised from pathlib (RuntimeError, ValueError) through analyze."""
    small_command_bag(tmp_path / 'bag', 10)
    meta = tmp_path / 'bag' / 'metadata.yaml'
    document = yaml.safe_load(meta.read_text())
    document['rosbag2_bagfile_information']['relative_file_paths'] = [name]
    meta.write_text(yaml.safe_dump(document))
    if name == 'loop.mcap':
        (tmp_path / 'bag' / name).symlink_to(tmp_path / 'bag' / name)
    _one_line(_run('analyze', tmp_path / 'bag', '--out', tmp_path / 'r')[0], 'no file name')


def test_a_bag_of_commands_only_takes_its_sample_time_from_the_commands(tmp_path):
    """No odometry: the sample time was nan and the checker's w_max then raised ValueError
    (nan to integer) in every step count; a status named 'checker: r1 (foreign)' passed as the
    checker's."""
    import json
    from bag_helpers import command_cdr
    from formation_control.bag.writer import BagWriter
    from rclpy.serialization import serialize_message
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    for name, judged in (('checker: r1', True), ('checker: r1 (foreign)', False)):
        path = tmp_path / name.replace(' ', '_').replace(':', '')
        writer = BagWriter(path, compression='none', chunk_size=1 << 16)
        writer.add_topic('/r1/cmd_vel', 'geometry_msgs/msg/TwistStamped')
        writer.add_topic('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray')
        status = DiagnosticStatus(name=name, values=[KeyValue(key='omega_max', value='11.5')])
        writer.write('/diagnostics', 1, bytes(serialize_message(DiagnosticArray(
            status=[status]))))
        for k in range(20):
            writer.write('/r1/cmd_vel', k * 10_000_000, command_cdr(k * 10_000_000, 50.0))
        writer.close()
        proc, _ = _run('analyze', path, '--no-plots', '--out', path.with_suffix('.r'))
        assert proc.returncode == 0 and 'Traceback' not in proc.stderr, proc.stderr
        summary = json.loads((path.with_suffix('.r') / 'summary.json').read_text())
        assert summary['w_max_judged'] is judged
        if judged:
            assert summary['sample_time'] == pytest.approx(0.01)
            assert summary['robots']['r1']['omega_violation_steps'] == 20
