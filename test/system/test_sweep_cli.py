"""The sweep CLI as a user runs it: a process pool, one process and a Dask cluster started beside
it write the same results.csv, with the report and its figures."""
from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from formation_control.sweep import table

pytestmark = pytest.mark.untimed   # lockstep, refusals, CLIs: may share the machine

ROOT = Path(__file__).resolve().parents[2]
EX2 = ROOT / 'config' / 'example2_pentagon.yaml'
ACCEPTANCE_VARY = ['--vary', 'controller.eta_v=1.0..12.0', '--vary', 'formation.radius=0.5..3.0']


def _run_cli(out: Path, *extra: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, '-m', 'formation_control.cli.sweep', str(EX2),
                           *ACCEPTANCE_VARY, '--samples', '12', '--seed', '5', '--duration',
                           '6', '--out', str(out), *extra], capture_output=True, text=True,
                          timeout=240, cwd=ROOT)


@pytest.fixture(scope='module')
def pool_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp('sweep') / 'pool'
    done = _run_cli(out, '--workers', '2')
    assert done.returncode == 0, done.stderr
    return out


def test_cli_pool_writes_table_report_and_figures(pool_run):
    rows = table.read(pool_run / 'results.csv')
    assert len(rows) == 12 and [r['sample'] for r in rows] == [str(i) for i in range(12)]
    assert list(rows[0])[:3] == ['sample', 'controller.eta_v', 'formation.radius']
    for column in ('b_D', 'b_e_theta', 'T_D', 'max_D_final', 'max_D_after_settle',
                   'violation_steps', 'clamped_steps', 'min_separation', 'verdict',
                   'cond_9', 'cond_13', 'cond_14', 'cond_38', 'cond_39', 'slot_check',
                   'D_broken_until', 'first_violation_time', 'reason'):
        assert column in rows[0]
    report_md = (pool_run / 'report.md').read_text()
    assert '# Sweep of' in report_md and '| PASS | ' in report_md
    for name in ('D_vs_bound.png', 'within_bounds.png', 'parameters.png'):
        assert (pool_run / name).stat().st_size > 10_000
        assert f'({name})' in report_md


def test_cli_one_process_gives_the_same_table_as_the_pool(pool_run, tmp_path):
    done = _run_cli(tmp_path / 'one', '--workers', '1')
    assert done.returncode == 0, done.stderr
    assert (tmp_path / 'one' / 'results.csv').read_bytes() == (
        pool_run / 'results.csv').read_bytes()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return int(s.getsockname()[1])


def test_cli_on_a_dask_cluster_gives_the_same_table(pool_run, tmp_path):
    port = _free_port()
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get('PYTHONPATH', ''))
    log = (tmp_path / 'dask.log').open('w')
    scheduler = subprocess.Popen([sys.executable, '-m', 'distributed.cli.dask_scheduler',
                                  '--host', '127.0.0.1', '--port', str(port),
                                  '--dashboard-address', ':0', '--no-show'],
                                 stdout=log, stderr=log, env=env)
    worker = subprocess.Popen([sys.executable, '-m', 'distributed.cli.dask_worker',
                               f'tcp://127.0.0.1:{port}', '--nworkers', '1', '--nthreads', '2',
                               '--no-dashboard', '--local-directory', str(tmp_path / 'w')],
                              stdout=log, stderr=log, env=env)
    try:
        deadline = time.monotonic() + 60
        done = None
        while time.monotonic() < deadline:
            done = _run_cli(tmp_path / 'dask', '--scheduler', f'tcp://127.0.0.1:{port}')
            if done.returncode == 0 or 'cannot reach' not in done.stderr:
                break
            time.sleep(1.0)            # the scheduler is still starting
        assert done is not None and done.returncode == 0, done.stderr if done else ''
        assert 'Dask cluster' in done.stdout
        assert (tmp_path / 'dask' / 'results.csv').read_bytes() == (
            pool_run / 'results.csv').read_bytes()
    finally:
        for proc in (worker, scheduler):
            proc.terminate()
        for proc in (worker, scheduler):
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                proc.kill()
        log.close()
