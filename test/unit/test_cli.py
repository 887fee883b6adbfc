"""The offline CLIs: simulate and check_formation (files, exit codes, messages)."""
import csv
import json

import pytest

from formation_control.cli import check_formation, simulate


def test_simulate_writes_csv_and_summary(tmp_path, root, capsys):
    assert simulate.main([str(root / 'config/example3_square.yaml'), '--duration', '2',
                          '--out', str(tmp_path)]) == 0
    with (tmp_path / 'trajectory.csv').open() as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == ('t,robot,x,y,theta,v_cmd,omega_cmd,v,omega,D,e_theta,wheel_right,'
                             'wheel_left').split(',')
    assert len(rows) == 201 * 5
    assert [r['robot'] for r in rows[:5]] == ['leader', 'robot1', 'robot2', 'robot3', 'robot4']
    assert float(rows[5]['t']) == pytest.approx(0.01)
    summary = json.loads((tmp_path / 'summary.json').read_text())
    assert set(summary['robots']) == {'leader', 'robot1', 'robot2', 'robot3', 'robot4'}
    assert summary['robots']['robot2']['omega_violation_steps'] == 0
    assert 'no robot exceeds' in capsys.readouterr().out


def test_simulate_bad_config_exit_2(tmp_path, capsys):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('/**:\n  ros__parameters:\n    robot: {wheel_radius: -1}\n')
    with pytest.raises(SystemExit) as info:
        simulate.main([str(bad), '--out', str(tmp_path)])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert 'robot.wheel_radius' in err and 'Traceback' not in err


def test_check_formation_exit_codes(root, capsys):
    assert check_formation.main([str(root / 'config/example2_pentagon.yaml')]) == 0
    assert 'Result: PASS' in capsys.readouterr().out
    assert check_formation.main([str(root / 'config/example3_square.yaml')]) == 1
    out = capsys.readouterr().out
    assert 'FAIL (38)' in out and 'FAIL robot2 (follower 2' in out
    assert out.count('breach: direction rate') == 4
    with pytest.raises(SystemExit) as info:
        check_formation.main(['/no/such.yaml'])
    assert info.value.code == 2


def test_check_formation_json(root, capsys):
    assert check_formation.main([str(root / 'config/example1_single.yaml'), '--json']) == 0
    data = json.loads(capsys.readouterr().out)
    assert round(data['bounds']['leader']['b_D'], 3) == 0.163
    assert data['ok'] is True


def test_check_formation_simulate_finds_the_start_transient_the_conditions_miss(
        root, tmp_path, capsys):
    """Followers placed on their slots: every condition holds, yet (7) spikes near D = 0 at the
    start and one follower breaches w_max; --simulate says so, the exit code stays 0."""
    import subprocess
    import sys
    config = tmp_path / 'ring8_on_slots.yaml'
    subprocess.run([sys.executable, str(root / 'scripts/ring_config.py'), '8', '--behind', '0',
                    '--out', str(config)], check=True)
    assert check_formation.main([str(config)]) == 0
    out = capsys.readouterr().out
    assert 'Result: PASS' in out and '--simulate checks the start' in out
    assert check_formation.main([str(config), '--simulate', '20']) == 0
    out = capsys.readouterr().out
    assert 'WARN robot3' in out and 'w_max exceeded by robot3' in out
    assert check_formation.main([str(config), '--simulate', '20', '--json']) == 0
    data = json.loads(capsys.readouterr().out)
    assert data['ok'] is True
    assert data['simulated']['robot3']['omega_violation_steps'] > 0
    assert data['simulated']['robot1']['omega_violation_steps'] == 0
    # the shipped ring starts followers 1 m behind their slots: clean
    assert check_formation.main([str(root / 'config/ring20.yaml'), '--simulate', '20']) == 0
    assert 'no w_max violation in the simulated run' in capsys.readouterr().out
