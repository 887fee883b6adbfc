"""When a process loads its compiled hot paths (core.hot_path.compiled): after enough messages
on the Python path to pay for the load, or at once with FORMATION_CONTROL_COMPILE_AFTER=0."""
import pytest

from formation_control.core.hot_path import compiled as hot


CASES = [('', hot.COMPILE_AFTER), ('0', 0), ('250', 250), ('-1', hot.COMPILE_AFTER),
         ('1e3', hot.COMPILE_AFTER), ('9' * 40, hot.COMPILE_AFTER)]


@pytest.mark.parametrize('text, expected', CASES)
def test_compile_after_reads_the_environment_or_refuses_in_one_line(
        monkeypatch, capsys, text, expected):
    monkeypatch.setenv('FORMATION_CONTROL_COMPILE_AFTER', text)
    assert hot.compile_after() == expected
    err = capsys.readouterr().err
    assert (err.count('\n') == 1 and 'not an integer >= 0' in err) == (
        text not in ('', '0', '250'))


def test_the_loader_starts_after_so_many_python_path_messages(monkeypatch):
    start = hot.threading.Event()
    monkeypatch.setattr(hot, '_START', start)
    monkeypatch.setattr(hot, '_AFTER', [3])
    monkeypatch.setattr(hot, '_TAKEN', [0])
    hot.python_path_taken()
    hot.python_path_taken()
    assert not start.is_set()
    hot.python_path_taken()
    assert start.is_set()
