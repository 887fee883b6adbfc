"""Monte Carlo sweeps: the sampled space, the rows against ``simulate`` and an independent
re-simulation, the table wherever it ran (one process, a pool, a Dask cluster), the report,
counterexamples and the CLI's refusals."""
from __future__ import annotations

import csv
import io
import math
from dataclasses import replace
import socket
from pathlib import Path
from typing import List

import numpy as np
import pytest
from numpy.testing import assert_allclose

from formation_control.cli import sweep as sweep_cli
from formation_control.core.config.parser import load_scenario, read_params_file
from formation_control.core.config.errors import ParameterError
from formation_control.core.reference.feasibility import check_scenario
from formation_control.core.control.slots import slot_goal
from formation_control.core.simulation.simulator import COLUMNS, simulate, simulate_reference
from formation_control.sweep import executors, table
from formation_control.sweep.evaluate import (FAIL, INVALID, PASS, SweepRow, SweepSpec,
                                              evaluate_samples, sample_scenario)
from formation_control.sweep.executors import Progress, tasks_of
from formation_control.sweep.findings import counterexample_config, counterexamples
from formation_control.sweep.space import draw_sample, parse_vary

ROOT = Path(__file__).resolve().parents[2]
EX2 = ROOT / 'config' / 'example2_pentagon.yaml'
EX3 = ROOT / 'config' / 'example3_square.yaml'
ACCEPTANCE_VARY = ['--vary', 'controller.eta_v=1.0..12.0', '--vary', 'formation.radius=0.5..3.0']


def _spec(config: Path = EX2, vary=('controller.eta_v=1.0..12.0', 'formation.radius=0.5..3.0'),
          seed: int = 1, duration: float = 10.0, pose_radius=None) -> SweepSpec:
    base = read_params_file(config)
    followers = len(load_scenario(config).follower_names)
    return SweepSpec(base, tuple(parse_vary(v) for v in vary), seed, duration, pose_radius,
                     followers)


def test_parse_vary_accepts_a_numeric_parameter():
    r = parse_vary('controller.eta_v=1.0..12')
    assert (r.name, r.low, r.high) == ('controller.eta_v', 1.0, 12.0)
    assert parse_vary('formation.radius=2..2').draw(0.7) == 2.0


@pytest.mark.parametrize('text, words', [
    ('controller.eta=1..2', 'did you mean controller.eta_v'),
    ('formation.angles=0..1', 'only a number can be varied'),
    ('duration=1..2', '--duration'),
    ('controller.eta_v=3..1', 'is above HI'),
    ('controller.eta_v=1..inf', 'finite'),
    ('controller.eta_v=a..b', 'must be numbers'),
    ('controller.eta_v=1-2', 'LO..HI'),
    ('controller.eta_v', 'NAME=LO..HI'),
])
def test_parse_vary_refuses_with_a_reason(text, words):
    with pytest.raises(ParameterError) as info:
        parse_vary(text)
    assert words in str(info.value)


def test_a_sample_depends_on_seed_and_index_only():
    ranges = (parse_vary('controller.eta_v=1..12'), parse_vary('formation.radius=0.5..3'))
    a = draw_sample(ranges, 7, 3, 5, True)
    assert a == draw_sample(ranges, 7, 3, 5, True)
    assert a != draw_sample(ranges, 8, 3, 5, True)
    assert 1.0 <= a.values[0] < 12.0 and 0.5 <= a.values[1] < 3.0
    assert a.pose_draws is not None and len(a.pose_draws) == 5
    values = np.array([draw_sample(ranges, 7, i, 5, False).values for i in range(2000)])
    assert_allclose(values.mean(axis=0), [6.5, 1.75], rtol=0.03)   # uniform over the ranges


def test_random_starts_lie_within_the_radius_of_their_slots():
    spec = _spec(pose_radius=0.4)
    headings = []
    for index in range(5):
        _, scenario = sample_scenario(spec, spec.sample(index))
        lx, ly, lth = scenario.leader_initial_pose
        for start, slot in zip(scenario.formation.initial_poses, scenario.formation.slots):
            gx, gy = slot_goal(lx, ly, lth, slot.radius, slot.angle)
            assert math.hypot(start[0] - gx, start[1] - gy) <= 0.4 + 1e-12
            headings.append(start[2])
    assert min(headings) < -1.5 and max(headings) > 1.5       # any heading


@pytest.fixture(scope='module')
def ex3_rows() -> List[SweepRow]:
    """Example 3 with random starts: samples that exceed w_max and clamp the wheels."""
    spec = _spec(EX3, ('controller.eta_v=2..12', 'formation.radius=0.5..1.5'), seed=1,
                 duration=8.0, pose_radius=1.0)
    return evaluate_samples(spec, 0, 6)


def test_rows_equal_what_simulate_reports(ex3_rows):
    spec = _spec(EX3, ('controller.eta_v=2..12', 'formation.radius=0.5..1.5'), seed=1,
                 duration=8.0, pose_radius=1.0)
    assert any(r.measured and r.measured.violation_steps for r in ex3_rows[:4])
    assert any(r.measured and r.measured.clamped_steps for r in ex3_rows[:4])
    for row in ex3_rows[:4]:
        _, scenario = sample_scenario(spec, spec.sample(row.sample))
        result = simulate(scenario)
        summary = result.summary()
        m = row.measured
        assert m is not None
        assert m.max_D_final == max(summary[n]['final_D'] for n in scenario.follower_names)
        omega = np.abs(result.history[:-1, :, COLUMNS.index('omega_cmd')])
        assert m.violation_steps == int((omega > scenario.robot.omega_max).sum())
        assert m.clamped_steps == int(result.history[:-1, :, COLUMNS.index('saturated')].sum())
        assert_allclose(m.min_separation, result.separation().closest.minimum, rtol=1e-15)
        report = check_scenario(scenario)
        assert m.b_D == max(b.b_D for b in report.bounds.values())
        assert row.verdicts.overall == (PASS if report.ok else FAIL)


def test_rows_agree_with_the_plain_python_simulation(ex3_rows):
    spec = _spec(EX3, ('controller.eta_v=2..12', 'formation.radius=0.5..1.5'), seed=1,
                 duration=8.0, pose_radius=1.0)
    for row in ex3_rows[1:4]:
        _, scenario = sample_scenario(spec, spec.sample(row.sample))
        history = simulate_reference(scenario)
        m = row.measured
        assert m is not None
        assert_allclose(m.max_D_final, history[-1, 1:, COLUMNS.index('D')].max(), atol=1e-6)
        omega = np.abs(history[:-1, :, COLUMNS.index('omega_cmd')])
        assert m.violation_steps == int((omega > scenario.robot.omega_max).sum())


def test_a_refused_sample_is_a_row_with_its_reason():
    spec = _spec(vary=('robot.max_linear_speed=0.3..2.0',), duration=2.0)
    rows = evaluate_samples(spec, 0, 12)
    refused = [r for r in rows if r.verdicts.overall == INVALID]
    assert refused and len(refused) < len(rows)
    assert all('robot.max_linear_speed' in r.reason and r.measured is None for r in refused)
    written = {r['sample']: r for r in csv.DictReader(io.StringIO(
        table.render(spec.ranges, rows)))}
    assert written[str(refused[0].sample)]['reason'] == refused[0].reason
    assert written[str(refused[0].sample)]['verdict'] == INVALID
    assert written[str(refused[0].sample)]['max_D_final'] == ''


def test_rows_do_not_depend_on_how_samples_are_batched():
    spec = _spec(duration=3.0)
    whole = evaluate_samples(spec, 0, 9)
    parts = evaluate_samples(spec, 0, 4) + evaluate_samples(spec, 4, 5) + evaluate_samples(
        spec, 5, 9)
    assert table.render(spec.ranges, whole) == table.render(spec.ranges, parts)


def test_counterexample_config_reproduces_the_row(ex3_rows, tmp_path):
    spec = _spec(EX3, ('controller.eta_v=2..12', 'formation.radius=0.5..1.5'), seed=1,
                 duration=8.0, pose_radius=1.0)
    fake = [r for r in ex3_rows if r.measured and r.measured.violation_steps]
    path = tmp_path / 'c.yaml'
    path.write_text(counterexample_config(spec, fake[0], 'ex3.yaml'))
    scenario = load_scenario(path)
    result = simulate(scenario)
    m = fake[0].measured
    assert scenario.duration == 8.0
    assert max(result.summary()[n]['final_D'] for n in scenario.follower_names) == m.max_D_final
    omega = np.abs(result.history[:-1, :, COLUMNS.index('omega_cmd')])
    assert int((omega > scenario.robot.omega_max).sum()) == m.violation_steps
    assert [c.row.sample for c in counterexamples(ex3_rows)] == [
        r.sample for r in ex3_rows if r.verdicts.overall == PASS and r.measured
        and (r.measured.violation_steps or 'no' in (r.measured.D_bound_held,
                                                    r.measured.e_theta_bound_held))]


def test_tasks_cover_every_sample_once():
    for count, workers in ((1, 2), (48, 2), (10_000, 2), (97, 8)):
        tasks = tasks_of(count, workers)
        covered = [i for a, b in tasks for i in range(a, b)]
        assert covered == list(range(count))
        assert max(b - a for a, b in tasks) <= executors.MAX_TASK


def test_progress_lines_say_done_rate_and_eta():
    lines: List[str] = []
    progress = Progress(100, lines.append, every=0.0)
    progress.add(40)
    progress.add(60)         # done: no line
    assert len(lines) == 1 and lines[0].startswith('sweep: 40 / 100 scenarios, ')
    assert 'scenarios/s, ETA' in lines[0]


@pytest.mark.parametrize('args, words', [
    (['--samples', '0'], '--samples 0'),
    (['--samples', '4', '--duration', 'nan'], '--duration nan'),
    (['--samples', '4', '--random-initial-poses', '-1'], '--random-initial-poses'),
    (['--samples', '4', '--workers', '0'], '--workers 0'),
    (['--samples', '4', '--scheduler', 'localhost'], 'tcp://HOST:PORT'),
    (['--samples', '4', '--vary', 'bogus.name=1..2'], 'bogus.name'),
    (['--samples', '4', '--vary', 'controller.eta_v=1..2'], 'given twice'),
    (['--samples', '4', '-p', 'robot.wheel_radius:=-1'], 'robot.wheel_radius'),
])
def test_cli_refuses_bad_input_in_one_line(tmp_path, capsys, args, words):
    argv = [str(EX2), '--vary', 'controller.eta_v=1..12', '--out', str(tmp_path / 'o')] + args
    with pytest.raises(SystemExit) as info:
        sweep_cli.main(argv)
    assert info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert words in err and len(err.splitlines()) == 1 and 'Traceback' not in err
    assert not (tmp_path / 'o' / 'results.csv').exists()


def test_cli_refuses_a_non_empty_out(tmp_path, capsys):
    (tmp_path / 'keep.txt').write_text('mine')
    with pytest.raises(SystemExit) as info:
        sweep_cli.main([str(EX2), '--vary', 'controller.eta_v=1..12', '--samples', '2',
                        '--out', str(tmp_path)])
    assert info.value.code == 2
    assert 'not an empty directory' in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ['keep.txt']


def test_cli_all_samples_refused_is_exit_2_with_the_table(tmp_path, capsys):
    with pytest.raises(SystemExit) as info:
        sweep_cli.main([str(EX2), '--vary', 'robot.max_linear_speed=1..2', '--samples', '3',
                        '--duration', '1', '--workers', '1', '--out', str(tmp_path / 'o')])
    assert info.value.code == 2
    assert 'every sample was refused' in capsys.readouterr().err
    assert len(table.read(tmp_path / 'o' / 'results.csv')) == 3


def test_cli_unreachable_scheduler_is_one_line_exit_2(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(executors, 'SCHEDULER_TIMEOUT', 1.0)
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        port = s.getsockname()[1]        # closed again: nobody listens there
    with pytest.raises(SystemExit) as info:
        sweep_cli.main([str(EX2), '--vary', 'controller.eta_v=1..12', '--samples', '2',
                        '--scheduler', f'tcp://127.0.0.1:{port}', '--out', str(tmp_path / 'o')])
    assert info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert 'cannot reach the Dask scheduler' in err and len(err.splitlines()) == 1


@pytest.mark.parametrize('pose_radius,clip', [(None, False), (1.0, False), (1.0, True)])
def test_acceptance_sweep_agrees_with_an_independent_simulation(pose_radius, clip):
    """Example 2 over eta_v in [1, 12] and R_f in [0.5, 3], 48 samples of 40 s (as configured,
    and with random starts, which exceed w_max with the paper's law and never with the clip):
    every row's max_D_final (1e-6 m) and violation_steps as a second implementation of the
    law finds them."""
    from independent_sim import Batch, run
    spec = _spec(duration=40.0, seed=0, pose_radius=pose_radius)
    if clip:
        spec = replace(spec, base={**spec.base, 'controller.theta_d_rate_limit': 'on'})
    rows = evaluate_samples(spec, 0, 48)
    assert len(rows) == 48 and all(r.measured is not None for r in rows)
    if pose_radius is not None and not clip:
        assert sum(r.measured.violation_steps > 0 for r in rows) >= 5
    if clip:
        assert sum(r.measured.violation_steps for r in rows) == 0
    scenarios = [sample_scenario(spec, spec.sample(r.sample))[1] for r in rows]
    leader = [sc.leader_initial_pose for sc in scenarios]
    poses = np.array([[lp] + list(sc.formation.initial_poses) for lp, sc in zip(leader,
                                                                                scenarios)])
    slots = [[(0.0, 0.0)] + [(s.radius, s.angle) for s in sc.formation.slots]
             for sc in scenarios]

    def each(get):
        return np.array([get(sc) for sc in scenarios], dtype=float)

    batch = Batch(poses, np.array(slots)[:, :, 0], np.array(slots)[:, :, 1],
                  np.array([sc.trajectory.center for sc in scenarios]),
                  np.array([[sc.trajectory.radius] * 2 for sc in scenarios]),
                  each(lambda sc: sc.trajectory.period), each(lambda sc: sc.robot.wheel_radius),
                  each(lambda sc: sc.robot.wheel_base), each(lambda sc: sc.robot.max_wheel_speed),
                  each(lambda sc: sc.robot.v_max), each(lambda sc: sc.robot.omega_max),
                  each(lambda sc: sc.controller.eta_v), each(lambda sc: sc.controller.eta_omega),
                  each(lambda sc: sc.controller.omega_margin))
    other = run(batch, 0.01, 4000, clip=clip)
    assert_allclose([r.measured.max_D_final for r in rows], other['final_D'][:, 1:].max(axis=1),
                    atol=1e-6)
    assert [r.measured.violation_steps for r in rows] == other['violations'].tolist()


def test_broken_bounds_say_until_when(ex3_rows):
    """A row that exceeds w_max says when it first did; one that keeps its bounds says
    nothing of when they broke."""
    for row in ex3_rows:
        m = row.measured
        assert m is not None
        assert (m.violation_steps > 0) == (m.first_violation_time == m.first_violation_time)
        if m.D_bound_held != 'no':
            assert math.isnan(m.D_broken_until)
        else:
            assert 0.0 <= m.D_broken_until <= 8.0
    spec = _spec(EX3, ('controller.eta_v=2..12', 'formation.radius=0.5..1.5'), seed=1,
                 duration=8.0, pose_radius=1.0)
    row = next(r for r in ex3_rows if r.measured and r.measured.violation_steps)
    _, scenario = sample_scenario(spec, spec.sample(row.sample))
    result = simulate(scenario)
    omega = np.abs(result.history[:-1, :, COLUMNS.index('omega_cmd')])
    first = int(np.flatnonzero((omega > scenario.robot.omega_max).any(axis=1))[0])
    assert_allclose(row.measured.first_violation_time, first * 0.01, rtol=1e-12)


def test_a_worker_that_fails_is_one_line_exit_1(tmp_path, capsys, monkeypatch):
    def broken(*_args):
        raise RuntimeError('disk full')
    monkeypatch.setattr(executors, 'evaluate_samples', broken)
    with pytest.raises(SystemExit) as info:
        sweep_cli.main([str(EX2), '--vary', 'controller.eta_v=1..12', '--samples', '2',
                        '--workers', '1', '--out', str(tmp_path / 'o')])
    assert info.value.code == 1
    err = capsys.readouterr().err.strip()
    assert err == 'sweep: a worker failed: RuntimeError: disk full'


def test_a_full_disk_is_one_line_exit_1_and_no_partial_table(tmp_path, capsys, monkeypatch):
    write_text = Path.write_text

    def full(self, *args, **kwargs):      # the disk fills while the table is written
        if self.name.endswith('.partial'):
            raise OSError(28, 'No space left on device')
        return write_text(self, *args, **kwargs)
    monkeypatch.setattr(Path, 'write_text', full)
    out = tmp_path / 'o'
    out.mkdir()
    with pytest.raises(SystemExit) as info:
        sweep_cli.main([str(EX2), '--vary', 'controller.eta_v=1..12', '--samples', '2',
                        '--duration', '1', '--workers', '1', '--out', str(out)])
    assert info.value.code == 1
    err = capsys.readouterr().err.strip()
    assert err.endswith('No space left on device') and len(err.splitlines()) == 1
    assert 'cannot write' in err and not list(out.glob('*.partial'))


def test_rows_say_assumption_1_and_the_rearmed_promise_as_simulate_does():
    """cond_5 from every robot's cos e_theta(0); T_D_rearmed and D_rearmed_held as the
    simulator's per-robot summary gives them (the largest, every robot's held)."""
    spec = _spec(duration=30.0, seed=4, pose_radius=0.5,
                 vary=('controller.eta_v=4..12', 'formation.radius=1..3'))
    rows = evaluate_samples(spec, 0, 6)
    assert all(r.verdicts.cond_5 == FAIL for r in rows)       # random headings: outside
    for row in rows[:3]:
        _, scenario = sample_scenario(spec, spec.sample(row.sample))
        result = simulate(scenario)
        summary = result.summary()
        held = [r['D_rearmed_held'] for r in summary.values()]
        m = row.measured
        assert m is not None and m.D_rearmed_held != 'no'
        assert m.D_rearmed_held == ('yes' if all(h == 'yes' for h in held) else '')
        if m.D_rearmed_held:
            assert_allclose(m.T_D_rearmed, max(r['T_D_rearmed'] for r in summary.values()))
            assert m.D_rearmed_ratio <= 1.0
    inside = _spec(duration=5.0, seed=4, vary=('controller.eta_v=4..12',))
    starts = read_params_file(EX2)
    assert evaluate_samples(inside, 0, 1)[0].verdicts.cond_5 == FAIL   # Example 2's own starts
    # on the slots at t = 0 with the leader's heading: the slots move up to 0.198 rad off it
    lined_up = dict(starts, **{'formation.initial_poses': None, 'feasibility.delta_theta': 0.95})
    aligned = replace(inside, base=lined_up)
    assert evaluate_samples(aligned, 0, 1)[0].verdicts.cond_5 == PASS
    cells = dict(zip(table.header(aligned.ranges),
                     table.cells(evaluate_samples(aligned, 0, 1)[0])))
    assert cells['cond_5'] == PASS and cells['D_rearmed_held'] in ('yes', '')


@pytest.mark.parametrize('answer', [b'', b'HTTP/1.1 400 Bad Request\r\n\r\n', None])
def test_cli_a_listener_that_is_not_dask_is_one_line_exit_2_in_time(tmp_path, capsys,
                                                                    monkeypatch, answer):
    """A port that accepts and says nothing, closes, or speaks HTTP: one line, exit 2,
    within the scheduler timeout (it hung over 45 s, then left a traceback)."""
    import threading
    import time
    monkeypatch.setattr(executors, 'SCHEDULER_TIMEOUT', 1.0)
    server = socket.socket()
    server.bind(('127.0.0.1', 0))
    server.listen(4)
    port = server.getsockname()[1]
    held = []

    def serve():
        try:
            while True:
                conn, _ = server.accept()
                if answer is None:
                    held.append(conn)             # accepts and says nothing
                else:
                    conn.sendall(answer)
                    conn.close()
        except OSError:
            pass
    threading.Thread(target=serve, daemon=True).start()
    start = time.monotonic()
    try:
        with pytest.raises(SystemExit) as info:
            sweep_cli.main([str(EX2), '--vary', 'controller.eta_v=1..12', '--samples', '2',
                            '--scheduler', f'tcp://127.0.0.1:{port}',
                            '--out', str(tmp_path / 'o')])
    finally:
        server.close()
        for conn in held:
            conn.close()
    assert info.value.code == 2 and time.monotonic() - start < 10.0
    err = capsys.readouterr().err.strip()
    assert 'cannot reach the Dask scheduler' in err and len(err.splitlines()) == 1, err


@pytest.mark.parametrize('address', ['http://127.0.0.1:8786', 'tls://127.0.0.1:1',
                                     'ws://127.0.0.1:1'])
def test_cli_a_scheme_other_than_tcp_is_one_line_exit_2_at_once(tmp_path, capsys, address):
    """http:// printed its line, then a Client.__del__ traceback 20 s later; tls:// took 21 s
    to say that a worker failed: one line, before any connection."""
    import time
    start = time.monotonic()
    with pytest.raises(SystemExit) as info:
        sweep_cli.main([str(EX2), '--vary', 'controller.eta_v=1..12', '--samples', '2',
                        '--scheduler', address, '--out', str(tmp_path / 'o')])
    assert info.value.code == 2 and time.monotonic() - start < 2.0
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and 'give tcp://HOST:PORT' in err, err
