"""nodes.checker.diagnostics_due: what the checker's /diagnostics arrays hold, and when they
go out: realtime at once, lockstep as of the steps before their stamp."""
from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticStatus

from formation_control.nodes.checker.diagnostics_due import DiagnosticsDue, WAIT_LIMIT
from formation_control.nodes.checker.robot_watch import RobotWatch

STEP = 10_000_000
PERIOD = 1_000_000_000


def _status(watch):
    return DiagnosticStatus(name=watch.name, message=str(watch.commands))


def _due(separation=True):
    robots = {name: RobotWatch(name, 11.5) for name in ('leader', 'robot1')}
    sent = []
    samples = [0]

    def separation_of():
        return DiagnosticStatus(name='separation', message=str(samples[0]))
    due = DiagnosticsDue(robots, STEP, PERIOD, _status, separation_of if separation else None,
                         lambda stamp, statuses: sent.append(
                             (stamp, [(s.name, s.message) for s in statuses])))
    return robots, due, sent, samples


def _command(due, watch, stamp):
    watch.commands += 1
    watch.last_stamp = stamp
    due.judged(watch)


def test_realtime_sends_what_it_holds_at_once():
    robots, due, sent, _ = _due()
    robots['leader'].commands = 3
    due.now(5)
    assert sent == [(5, [('leader', '3'), ('robot1', '0'), ('separation', '0')])]


def test_lockstep_arrays_hold_each_robots_commands_before_their_stamp_in_any_arrival_order():
    robots, due, sent, samples = _due()
    leader, robot1 = robots['leader'], robots['robot1']
    for k in range(99):
        _command(due, leader, k * STEP)
        _command(due, robot1, k * STEP)
        samples[0] += 1
        due.sampled(k * STEP)
    # the leader's step 99 and 100 come before robot1's step 99 (the checker served the
    # leader's topic first): its status is the one of step 99
    _command(due, leader, 99 * STEP)
    _command(due, leader, 100 * STEP)
    samples[0] += 1
    due.sampled(99 * STEP)
    assert sent == []
    _command(due, robot1, 99 * STEP)
    assert sent == [(PERIOD, [('leader', '100'), ('robot1', '100'), ('separation', '100')])]
    _command(due, robot1, 100 * STEP)
    assert len(sent) == 1                                # the next array is due at 2 s


def test_without_two_followers_there_is_no_separation_to_wait_for():
    robots, due, sent, _ = _due(separation=False)
    _command(due, robots['leader'], PERIOD - STEP)
    _command(due, robots['robot1'], PERIOD - STEP)
    assert sent == [(PERIOD, [('leader', '1'), ('robot1', '1')])]


def test_a_robot_that_fell_silent_holds_an_array_back_at_most_the_wait_limit():
    robots, due, sent, samples = _due()
    _command(due, robots['leader'], PERIOD - STEP)
    due.sampled(PERIOD - STEP)
    due.look()
    assert sent == []
    due.first_taken[PERIOD] -= WAIT_LIMIT + 0.1
    due.look()
    assert sent == [(PERIOD, [('leader', '1'), ('robot1', '0'), ('separation', '0')])]
    assert due.next_at['robot1'] == 2 * PERIOD and due.taken == {}
    # a robot back after a gap: its first command takes every array it skipped
    _command(due, robots['leader'], 3 * PERIOD - STEP)
    due.sampled(3 * PERIOD - STEP)
    _command(due, robots['robot1'], 3 * PERIOD - STEP)
    assert [stamp for stamp, _ in sent] == [PERIOD, 2 * PERIOD, 3 * PERIOD]
