"""Figures and reports a reviewer can trust: one colour per robot in every figure (read back
from what was drawn), the paper's figure numbers, the omega spike clipped with its peak
written, violations shaded, snapshot times, applied and commanded told apart; ``analyze``
refusing a config that does not match the bag and using the one recorded with it; report.md
saying what was run."""
from __future__ import annotations

import contextlib
import io
import json
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest
from matplotlib.colors import to_rgb
from numpy.testing import assert_allclose

from bag_helpers import simulated_bag
from formation_control.presentation.colours import LEADER_COLOUR, robot_colours
from formation_control.analysis.metrics import analyze_bag
from formation_control.bag.reader import read_bag
from formation_control.core.config.parser import load_scenario

ROOT = Path(__file__).resolve().parents[2]
EX2 = ROOT / 'config' / 'example2_pentagon.yaml'
EX3 = ROOT / 'config' / 'example3_square.yaml'
RUN = json.dumps({'config': 'example3_square.yaml', 'time_mode': 'lockstep',
                  'layout': 'one process per node', 'duration': '24', 'commit': 'abc1234',
                  'date': '2026-12-14T10:00:00Z'})
#: robot2 of Example 3 exceeds w_max at t = 20.93 s with |omega_cmd| = 254 rad/s
SECONDS = 24.0


@pytest.fixture(scope='module')
def ex3_bag(tmp_path_factory):
    """24 s of Example 3 (robot2's violation at 20.93 s) as a bag with its config recorded."""
    path = tmp_path_factory.mktemp('ex3') / 'bag'
    return simulated_bag(path, load_scenario(EX3), SECONDS, config=EX3, run=RUN)


@pytest.fixture(scope='module')
def figures(ex3_bag):
    from formation_control.analysis.plots import figures_of
    analysis = analyze_bag(read_bag(ex3_bag), load_scenario(EX3))
    drawn = figures_of(analysis)
    yield analysis, drawn
    import matplotlib.pyplot as plt
    for fig in drawn.values():
        plt.close(fig)


def _drawn_colours(fig):
    """{robot: {colour, ...}} of every line and patch drawn for a robot (its gid)."""
    out = {}
    for ax in fig.axes:
        for artist in list(ax.lines) + list(ax.patches):
            name = artist.get_gid()
            if not name:
                continue
            colour = (artist.get_color() if hasattr(artist, 'get_color')
                      and not hasattr(artist, 'get_facecolor') else artist.get_facecolor())
            out.setdefault(name, set()).add(tuple(round(c, 3) for c in to_rgb(colour)))
    return out


def test_every_robot_has_one_colour_in_every_figure(figures):
    analysis, drawn = figures
    assert set(drawn) == {'trajectories.png', 'errors.png', 'bounds.png', 'velocities.png',
                          'wheels.png', 'separation.png'}
    expected = robot_colours(['robot1', 'robot2', 'robot3', 'robot4'])
    seen = {}
    for name, fig in drawn.items():
        for robot, colours in _drawn_colours(fig).items():
            assert len(colours) == 1, (name, robot, colours)
            seen.setdefault(robot, {})[name] = colours.pop()
    for robot, per_figure in seen.items():
        want = tuple(round(c, 3) for c in expected[robot])
        assert set(per_figure.values()) == {want}, (robot, per_figure)
    # each follower in every figure, the leader in every one but the wheels (it has none) and
    # the separation of the followers
    for robot in ('robot1', 'robot2', 'robot3', 'robot4'):
        assert set(seen[robot]) == set(drawn), robot
    assert set(seen['leader']) == set(drawn) - {'wheels.png', 'separation.png'}
    follower_colours = [expected[f] for f in ('robot1', 'robot2', 'robot3', 'robot4')]
    assert len(set(follower_colours)) == 4 and LEADER_COLOUR not in follower_colours


def test_colours_follow_the_config_order_not_the_names():
    colours = robot_colours(['zeta', 'alpha'])
    assert colours['zeta'] == robot_colours(['x'])['x']        # the first follower's colour
    assert colours['alpha'] != colours['zeta']
    from formation_control.nodes.plumbing.visuals import PALETTE
    assert tuple(PALETTE[0]) == colours['zeta']               # the markers use the same


def test_titles_carry_the_papers_figure_numbers(figures):
    _, drawn = figures
    titles = {name: fig.axes[0].get_title() for name, fig in drawn.items()}
    assert 'Figs. 5, 10, 11' in titles['trajectories.png']
    assert 'Fig. 6' in titles['errors.png']
    assert 'Fig. 8' in titles['bounds.png']
    assert 'Figs. 7, 12' in titles['velocities.png']
    ylabels = [ax.get_ylabel() for ax in drawn['errors.png'].axes]
    assert ylabels == ['$e_x$ [m]', '$e_y$ [m]', '$D$ [m]', '$e_\\theta$ [rad]']


def test_error_terms_are_the_slot_errors(figures):
    analysis, _ = figures
    m = analysis.robots['robot1']
    assert_allclose(np.hypot(m.e_x, m.e_y), m.D, atol=1e-12)


def test_the_omega_spike_is_clipped_and_its_peak_written(figures):
    analysis, drawn = figures
    peak = analysis.robots['robot2'].max_abs_omega_cmd
    assert peak > 200
    omega_axis = drawn['velocities.png'].axes[1]
    low, high = omega_axis.get_ylim()
    assert 11.5 < high < 0.2 * peak and low == -high
    texts = [t.get_text() for t in omega_axis.texts]
    assert any(re.match(r'robot2: peak -?25\d\.\d rad/s at t = 20\.9\d s', t) for t in texts)
    # without a spike nothing is clipped
    calm = drawn['velocities.png'].axes[0]
    assert not calm.texts


def test_every_violation_is_shaded_on_every_time_plot(figures):
    analysis, drawn = figures
    (episode,) = analysis.robots['robot2'].violations
    for name in ('errors.png', 'bounds.png', 'velocities.png', 'wheels.png'):
        for ax in drawn[name].axes:
            spans = [p for p in ax.patches if p.get_gid() == 'robot2']
            assert spans, (name, ax.get_ylabel())
            left, width = spans[0].get_x(), spans[0].get_width()
            assert left <= episode.start - analysis.t0 <= left + width


def test_trajectories_write_the_snapshot_times(figures):
    _, drawn = figures
    texts = [t.get_text() for t in drawn['trajectories.png'].axes[0].texts]
    assert texts[0] == 't = 0 s' and texts[-1] == 't = 24 s' and len(texts) == 5


def test_applied_and_commanded_are_told_apart(figures):
    _, drawn = figures
    v_axis = drawn['velocities.png'].axes[0]
    styles = {line.get_linestyle() for line in v_axis.lines if line.get_gid() == 'robot1'}
    assert styles == {'-', ':'}
    labels = v_axis.get_legend_handles_labels()[1]
    assert 'commanded (cmd_vel)' in labels and 'applied (odometry)' in labels


def _analyze(*args):
    """``analyze ARGS`` in this process (its main, as the console script calls it: a process
    of its own cost a second of start-up each), as a CompletedProcess."""
    from formation_control.cli.analyze import main
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main([str(a) for a in args])
        except SystemExit as exc:           # a refusal ends the CLI with its status
            code = exc.code if isinstance(exc.code, int) else 1
    return subprocess.CompletedProcess(['analyze', *map(str, args)], code, out.getvalue(),
                                       err.getvalue())


def _edited(tmp_path, old, new):
    path = tmp_path / 'edited.yaml'
    text = EX3.read_text()
    assert old in text
    path.write_text(text.replace(old, new))
    return path


@pytest.mark.parametrize('old, new, why', [
    ('followers: [robot1, robot2, robot3, robot4]', 'followers: [robot1, robot2, robot4, robot3]',
     'the run was recorded with followers robot1, robot2, robot3, robot4, the config has '
     'robot1, robot2, robot4, robot3'),
    ('sample_time: 0.01', 'sample_time: 0.02',
     "the config's sample time is 0.02 s, the run was recorded with 0.01 s"),
    ('semi_axes: [10.0, 5.0]', 'semi_axes: [10.0, 6.0]',
     "the reference path recorded in the bag is not the config's x_d(t) (ellipse; up to 1 m"),
])
def test_analyze_refuses_a_config_that_does_not_match(ex3_bag, tmp_path, old, new, why):
    out = tmp_path / 'report'
    proc = _analyze(ex3_bag, '--config', _edited(tmp_path, old, new), '--out', out,
                    '--no-plots', '--no-offline')
    assert proc.returncode == 2, proc.stdout + proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and 'does not match' in lines[0] and why in lines[0], lines
    assert not out.exists()


@pytest.mark.parametrize('given', [False, True])
def test_a_slow_run_of_its_own_config_is_a_finding_not_a_mismatch(tmp_path, given):
    """A realtime run short of CPU (odometry every 0.02 s, tau 0.01 s) with its config
    recorded: analyze exits 0 and says how fast the robots ran, in its output and the report,
    with or without --config of the same sample time."""
    bag = simulated_bag(tmp_path / 'bag', load_scenario(EX3), 4.0, config=EX3,
                        run='{"config": "example3_square.yaml"}', every=2)
    extra = ['--config', EX3] if given else []
    proc = _analyze(bag, *extra, '--out', tmp_path / 'r', '--no-plots')
    assert proc.returncode == 0, proc.stderr
    finding = ('the robots published odometry at 50.0 Hz mean of the 100 Hz of tau (slowest')
    assert finding in proc.stderr
    report = (tmp_path / 'r' / 'report.md').read_text()
    assert finding in report and '**A slow run**' in report
    assert 'Odometry per robot [Hz]: leader 50.0, robot1 50.0' in report
    assert 'the rate explains the difference' in report


def test_without_a_recorded_config_the_sampling_must_be_tau(tmp_path):
    bag = simulated_bag(tmp_path / 'bag', load_scenario(EX3), 2.0, every=2)
    proc = _analyze(bag, '--config', EX3, '--out', tmp_path / 'r', '--no-plots')
    assert proc.returncode == 2
    assert "the bag was sampled every 0.02 s, the config's sample time is 0.01 s" in proc.stderr


def test_analyze_refuses_another_examples_config(tmp_path):
    bag = simulated_bag(tmp_path / 'bag', load_scenario(EX3), 2.0)     # nothing recorded
    proc = _analyze(bag, '--config', EX2, '--out', tmp_path / 'r', '--no-plots')
    assert proc.returncode == 2
    assert ('follower(s) robot5 of the config have no data in the bag (it holds robot1, '
            'robot2, robot3, robot4)') in proc.stderr


def test_analyze_uses_the_recorded_config_and_says_so(ex3_bag, tmp_path):
    proc = _analyze(ex3_bag, '--out', tmp_path / 'r', '--no-plots', '--no-offline')
    assert proc.returncode == 0, proc.stderr
    assert ('analyze: no --config: using the config recorded with the run '
            '(example3_square.yaml)') in proc.stdout
    summary = json.loads((tmp_path / 'r' / 'summary.json').read_text())
    assert summary['robots']['robot2']['b_D'] is None      # --no-offline: no bounds
    assert summary['robots']['robot2']['final_D'] is not None
    assert summary['config'] == 'recorded with the run (example3_square.yaml)'


def test_analyze_without_any_config_says_what_it_leaves_out(tmp_path):
    bag = simulated_bag(tmp_path / 'bag', load_scenario(EX3), 2.0)
    proc = _analyze(bag, '--out', tmp_path / 'r')
    assert proc.returncode == 0, proc.stderr
    assert ('no --config and no config recorded in the bag: D, e_theta, the bounds b_D, '
            'b_e_theta, the offline comparison, errors.png and bounds.png are left out'
            ) in proc.stderr
    assert not (tmp_path / 'r' / 'errors.png').exists()
    assert (tmp_path / 'r' / 'velocities.png').exists()


def test_without_config_or_wheel_topics_the_wheel_clamp_is_not_judged(tmp_path):
    """A bag of another stack (odometry and commands only) and no config: the wheel limit is
    unknown, so the verdict says the clamp was not judged instead of never needed."""
    bag = simulated_bag(tmp_path / 'bag', load_scenario(EX3), 1.0, wheels=False)
    proc = _analyze(bag, '--out', tmp_path / 'r')
    assert proc.returncode == 0, proc.stderr
    report = (tmp_path / 'r' / 'report.md').read_text()
    assert 'the wheel clamp (1) not judged (no config and no wheel topic)' in report
    assert 'never needed' not in report
    header = next(line for line in report.splitlines() if 'wheel-clamped steps' in line)
    row = next(line for line in report.splitlines() if line.startswith('| robot1 |'))
    cells = dict(zip(header.split('|'), row.split('|')))
    assert cells[' violation steps '] == cells[' wheel-clamped steps '] == ' - '
    summary = json.loads((tmp_path / 'r' / 'summary.json').read_text())
    assert summary['robots']['robot1']['wheel_saturation_steps'] is None
    with_wheels = simulated_bag(tmp_path / 'wheels', load_scenario(EX3), 1.0)
    assert _analyze(with_wheels, '--out', tmp_path / 'w').returncode == 0
    assert 'the wheel clamp (1) never needed' in (tmp_path / 'w' / 'report.md').read_text()


def test_analyze_refuses_a_config_that_changes_a_recorded_parameter(ex3_bag, tmp_path):
    """One line, exit 2, unless --override-recorded-config, which warns and names it."""
    config = _edited(tmp_path, 'eta_omega: 10.0', 'eta_omega: 8.0')
    proc = _analyze(ex3_bag, '--config', config, '--out', tmp_path / 'r', '--no-plots',
                    '--no-offline')
    assert proc.returncode == 2, proc.stderr
    line = proc.stderr.strip().splitlines()
    assert len(line) == 1 and 'controller.eta_omega (8.0 vs 10.0)' in line[0]
    assert '--override-recorded-config' in line[0] and not (tmp_path / 'r').exists()
    proc = _analyze(ex3_bag, '--config', config, '--out', tmp_path / 'r', '--no-plots',
                    '--no-offline', '--override-recorded-config')
    assert proc.returncode == 0, proc.stderr
    assert ('warning: --config differs from the config recorded with the run in 1 '
            'parameter(s): controller.eta_omega (8.0 vs 10.0)') in proc.stderr
    assert 'controller.eta_omega (8.0 vs 10.0)' in (tmp_path / 'r' / 'report.md').read_text()


def test_report_says_what_was_run(ex3_bag, tmp_path):
    proc = _analyze(ex3_bag, '--config', EX3, '--out', tmp_path / 'r')
    assert proc.returncode == 0, proc.stderr
    report = (tmp_path / 'r' / 'report.md').read_text()
    for row in ('| config | `example3_square.yaml` |', '| time mode | lockstep |',
                '| layout | one process per node |', '| commit | `abc1234` |',
                '| date | 2026-12-14T10:00:00Z |', '| duration [s] | 24 asked, 24.00 recorded'):
        assert row in report, row
    assert report.startswith('# Run report: example3_square.yaml, lockstep of 4 followers')
    assert '**w_max exceeded by robot2 (' in report
    for eq, verdict in (('(9)', 'PASS'), ('(13)', 'PASS'), ('(14)', 'PASS'), ('(38)', 'FAIL'),
                        ('(39)', 'PASS')):
        assert re.search(rf'^\| {re.escape(eq)} \|.*\| {verdict} \|$', report, re.M), eq
    leader = report.index('## Virtual leader')
    followers = report.index('## Followers (4)')
    assert leader < followers
    assert '| leader |' not in report[followers:]
    table = report[followers:].split('\n\n')[2].splitlines()
    header = [c.strip() for c in table[0].strip('|').split(' | ')]
    unitless = {'robot', 'samples', 'violation steps', 'wheel-clamped steps'}
    assert all('[' in c for c in header if c not in unitless), header
    assert 'max \\|D - D_offline\\| [m]' in header
    rows = {line.split(' | ')[0].strip('| '): line for line in table[2:]}
    assert set(rows) == {'robot1', 'robot2', 'robot3', 'robot4'}
    d_offline = header.index('max \\|D - D_offline\\| [m]')
    for line in rows.values():
        assert float(line.strip('|').split(' | ')[d_offline]) < 1e-9
    for caption in ('cf. Figs. 5, 10, 11', 'cf. Fig. 6', 'cf. Fig. 8', 'cf. Figs. 7, 12'):
        assert caption in report
    assert '## Warnings' in report


def test_reader_accepts_the_padding_rclpy_serialize_message_adds():
    from rclpy.serialization import serialize_message
    from rosbags.typesys import Stores, get_typestore
    from sensor_msgs.msg import JointState
    from formation_control.bag.reader import deserialize
    msg = JointState(name=['wheel_left_joint', 'wheel_right_joint'], velocity=[1.5, -2.5])
    data = serialize_message(msg)
    store = get_typestore(Stores.ROS2_JAZZY)
    with pytest.raises(Exception, match='size mismatch'):
        store.deserialize_cdr(data, 'sensor_msgs/msg/JointState')     # rosbags alone refuses
    assert list(deserialize(store, data, 'sensor_msgs/msg/JointState').velocity) == [1.5, -2.5]
    with pytest.raises(Exception):
        deserialize(store, data[:40], 'sensor_msgs/msg/JointState')    # a cut message stays bad


def test_reading_a_bag_reports_progress_up_to_its_total(ex3_bag, capsys):
    from formation_control.cli.common import ProgressBar
    calls = []
    read_bag(ex3_bag, progress=lambda done, total: calls.append((done, total)))
    total = calls[-1][1]
    assert calls[-1] == (total, total) and total > 10_000
    assert [d for d, _ in calls] == sorted(d for d, _ in calls) and len(calls) >= 50
    bar = ProgressBar('analyze: reading')
    bar.enabled = True                         # as on a terminal
    bar(total // 2, total)
    bar(total, total)
    err = capsys.readouterr().err
    assert '\ranalyze: reading [' in err and ' 50.0%' in err and err.endswith('100.0%\n')


def test_a_run_that_left_the_baseline_band_exits_1(ex3_bag, tmp_path):
    moved = simulated_bag(tmp_path / 'moved', load_scenario(EX3), SECONDS, config=EX3,
                          shift=('robot1', 15.0, 1.0))
    proc = _analyze(moved, '--baseline', ex3_bag, '--settle', '10', '--out', tmp_path / 'r',
                    '--no-plots')
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert re.search(r'robot1: max \|D - D_baseline\| = (0\.99|1\.00)\d* m .*: EXCEEDED',
                     proc.stdout), proc.stdout
    assert 'robot3: max |D - D_baseline| = 0.0000 m' in proc.stdout
    assert 'the run left the baseline band' in proc.stderr


def test_the_checker_line_counts_what_went_wrong():
    """The one line run_formation.sh ends with (and report.md's counts) from a checker
    summary: the w_max verdict, foreign publishers, every non-zero counter, restarts."""
    from formation_control.presentation.checker_line import checker_line, main
    robot = {'omega_violation_steps': 3, 'first_omega_violation_time': 20.931,
             'foreign_commands': 7, 'deadline_misses': 2, 'restarts': [{'t': 3.0}]}
    summary = {'violating_robots': ['r1'], 'robots': {'r1': robot, 'leader': {}},
               'foreign_publishers': [{'node': '/teleop', 'topic': '/r1/cmd_vel'}]}
    assert checker_line(summary) == (
        'w_max exceeded by r1 (3 steps, first at t = 20.93 s); 1 foreign publisher(s) '
        '(/teleop on /r1/cmd_vel), 7 foreign commands dropped; 2 deadline misses; '
        '1 node restart(s)')
    assert checker_line({'violating_robots': [], 'robots': {}}) == 'no w_max violation'
    assert main(['/nonexistent/checker_summary.json']) == 1


def test_the_checker_line_says_when_the_robots_ran_slower_than_tau():
    """A realtime run short of CPU: the odometry's mean rate and the slowest robot, against
    1 / tau; nothing when every robot kept 0.95 / tau, nor from a summary without rates."""
    from formation_control.presentation.checker_line import checker_line

    def summary(**rates):
        return {'violating_robots': [], 'sample_time': 0.01,
                'robots': {n: {'state_rate': r} for n, r in rates.items()}}
    assert checker_line(summary(leader=15.2, r1=52.3, r2=99.1)) == (
        'no w_max violation; odometry at 55.5 Hz mean of the 100 Hz of tau (slowest leader '
        '15.2 Hz): the nodes were short of CPU or stalled')
    assert checker_line(summary(leader=99.9, r1=95.0)) == 'no w_max violation'
    assert 'slowest r1 94.0 Hz' in checker_line(summary(leader=99.9, r1=94.0))
    assert checker_line(summary(leader=None, r1=None)) == 'no w_max violation'
    assert checker_line({**summary(r1=10.0), 'sample_time': None}) == 'no w_max violation'


def test_the_checker_line_says_when_commands_came_late_after_their_state():
    from formation_control.presentation.checker_line import checker_line

    def summary(**robots):
        return {'violating_robots': [], 'sample_time': 0.01, 'robots': {
            n: {'timed_commands': timed, 'late_commands': late, 'max_command_delay': longest}
            for n, (timed, late, longest) in robots.items()}}
    assert checker_line(summary(r1=(500, 80, 0.43), r2=(500, 40, 1.21))) == (
        'no w_max violation; 120 of 1000 commands came more than one tau after their state '
        '(up to 1210 ms, r2): the nodes were short of CPU or the network slow')
    assert checker_line(summary(r1=(500, 60, 0.43), r2=(500, 40, 0.2))) == 'no w_max violation'
    slow = summary(r1=(500, 80, 0.43))
    slow['robots']['r1']['state_rate'] = 52.3       # the rate's part says why, once
    assert checker_line(slow) == (
        'no w_max violation; odometry at 52.3 Hz mean of the 100 Hz of tau (slowest r1 52.3 '
        'Hz): the nodes were short of CPU or stalled; 80 of 500 commands came more than one '
        'tau after their state (up to 430 ms, r1)')
    assert checker_line(summary(r1=(0, 0, None))) == 'no w_max violation'      # lockstep
    assert checker_line({'violating_robots': [], 'robots': {'r1': {}}}) == 'no w_max violation'


def test_a_robots_state_rate_counts_each_stamp_once():
    """The checker's rate of a robot's states: per second of their stamps, a repeated stamp
    (a lockstep tick published again) or an older one not counted."""
    from formation_control.nodes.checker.robot_watch import RobotWatch, robot_summary
    watch = RobotWatch('r1', 1.0)
    assert watch.state_rate is None
    for stamp in (10_000_000, 20_000_000, 20_000_000, 15_000_000, 30_000_000, 50_000_000):
        watch.stamped_state(stamp)
    assert watch.state_stamps == 4
    assert_allclose(watch.state_rate, 3 / 0.04)
    assert_allclose(robot_summary(watch)['state_rate'], 75.0)


def test_a_config_with_the_followers_in_another_order_is_refused_by_their_starts(tmp_path):
    """Nothing recorded but the data: followers in another order (robot2's D would come out
    from robot3's track) start where the config puts none of them."""
    bag = simulated_bag(tmp_path / 'bag', load_scenario(EX3), 2.0)
    config = _edited(tmp_path, 'followers: [robot1, robot2, robot3, robot4]',
                     'followers: [robot1, robot3, robot2, robot4]')
    proc = _analyze(bag, '--config', config, '--out', tmp_path / 'r', '--no-plots')
    assert proc.returncode == 2
    assert 'robot3 starts at' in proc.stderr and 'its first odometry is at' in proc.stderr


def test_a_recorded_config_with_another_w_max_than_its_checker_is_refused(tmp_path):
    """The checker's /diagnostics state the w_max it judged against; a recorded config that
    says another one is not this run's (it would invent violations)."""
    from formation_control.analysis.provenance import w_max_mismatch
    from formation_control.bag.reader import DiagnosticSample

    class FakeBag:
        robots = {'robot1': None}
        diagnostics = [DiagnosticSample(0.0, 'checker: robot1', 0, '', {'omega_max': '11.5'})]
    assert w_max_mismatch(FakeBag(), load_scenario(EX3)) is None
    FakeBag.diagnostics[0].values['omega_max'] = '6'
    assert 'judged against w_max = 6 rad/s, the config has 11.5' in w_max_mismatch(
        FakeBag(), load_scenario(EX3))


def test_a_legend_names_a_dozen_robots_and_counts_the_rest():
    """51 entries were taller than the figure, and its panels were squeezed flat."""
    from matplotlib.lines import Line2D
    from formation_control.analysis.figure_parts import LEGEND_ROBOTS, few_robots
    names = [f'robot{i}' for i in range(1, 51)]
    handles = [Line2D([], [], gid=n) for n in names] + [Line2D([], [])]
    labels = names + ['2 r = 0.135 m (contact)']
    kept, said = few_robots(handles, labels, keep=('robot31',))
    assert len(said) == len(kept) == LEGEND_ROBOTS + 2
    assert said[:LEGEND_ROBOTS - 1] == names[:LEGEND_ROBOTS - 1]
    assert said[LEGEND_ROBOTS - 1:] == ['robot31', '2 r = 0.135 m (contact)',
                                        'and 38 more robots']
    assert few_robots(handles[:5], labels[:5]) == (handles[:5], labels[:5])
