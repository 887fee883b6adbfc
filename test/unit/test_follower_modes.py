"""The follower's schedules (nodes/follower/strategies.py) on a stand-in law: what each returns to
publish for the poses it takes. No ROS graph, no node."""
import pytest

from formation_control.core.control.leader_predictor import LeaderPredictor
from formation_control.core.inputs.received import PoseVerdict
from formation_control.nodes.follower import strategies as follower_modes
from formation_control.nodes.follower.pose_checks import CheckedPose
from formation_control.nodes.follower.strategies import (Command, LockstepSchedule,
                                                         RealtimeSchedule)
from formation_control.nodes.plumbing.logs import OnceLogger

MS = 1_000_000
TAU_NS = 10 * MS


def take(pose):
    """A pose that passed the follower's check as the next of its stream."""
    return CheckedPose(pose, PoseVerdict.TAKE)


def jump(pose):
    """A pose that passed the check but moved more than the robot can."""
    return CheckedPose(pose, PoseVerdict.JUMP)


class StandInLaw:
    """What a schedule uses of the follower's law: records every command and restart."""

    neighbours = None

    def __init__(self):
        self.restarts = 0
        self.asked = []         # (leader, own, dt) of every command computed
        self.headings = []      # every own pose made continuous

    def own_pose(self, raw):
        self.headings.append(raw[2])
        return raw

    def command(self, leader, raw, dt, neighbours):
        assert neighbours is None
        self.own_pose(raw)
        self.asked.append((leader, raw, dt))
        return 0.3, 0.1

    def restart_estimator(self):
        self.restarts += 1


class Follower:
    """A schedule, its law and every line and command it gave."""

    def __init__(self, realtime=False, clock=None):
        self.law = StandInLaw()
        self.lines = []
        self.log = OnceLogger(self.lines.append)       # an episode ends after 1 s without it
        if clock is not None:
            self.log.episodes.now = lambda: clock['ns'] / 1e9     # the log's quiet time too
        self.sent = []          # (v, omega, stamp) of every command returned
        if realtime:
            predictor = LeaderPredictor(v_max=0.5, omega_max=2.0, tau=0.01, timeout=0.5)
            self.schedule = RealtimeSchedule(self.law, 'robot1', predictor, 0.01, 0.5,
                                             self.log, self.lines.append)
        else:
            self.schedule = LockstepSchedule(self.law, 'robot1', TAU_NS, self.lines.append)

    def leader(self, stamp, checked):
        self.sent += self.schedule.take_leader(stamp, checked)

    def own(self, stamp, checked):
        self.sent += self.schedule.take_own(stamp, checked)


def test_lockstep_computes_a_step_once_both_inputs_are_here_and_repeats_it_on_a_repeat():
    follower = Follower()
    follower.own(0, take((0.0, 0.0, 0.0)))
    assert follower.sent == []                       # the leader pose of t_0 is missing
    follower.leader(0, take((1.0, 0.0, 0.0)))
    assert follower.sent == [Command(0.3, 0.1, 0)]
    follower.own(0, take((0.0, 0.0, 0.0)))         # a repeated tick: the same answer again
    assert follower.sent == [Command(0.3, 0.1, 0)] * 2 and len(follower.law.asked) == 1
    follower.leader(TAU_NS, take((1.01, 0.0, 0.0)))
    assert len(follower.sent) == 2                   # the own odometry of t_1 is missing
    follower.own(TAU_NS, take((0.003, 0.0, 0.0)))
    assert [c.stamp for c in follower.sent] == [0, 0, TAU_NS]
    assert follower.law.asked[1] == ((1.01, 0.0, 0.0), (0.003, 0.0, 0.0), None)


def test_lockstep_joins_a_run_in_progress_and_says_so():
    follower = Follower()
    follower.leader(500 * TAU_NS, take((1.0, 0.0, 0.0)))
    follower.own(500 * TAU_NS, take((0.0, 0.0, 0.0)))
    assert follower.sent == [Command(0.3, 0.1, 500 * TAU_NS)]
    assert any('joining the lockstep run at step 500' in line for line in follower.lines)


@pytest.fixture
def clock(monkeypatch):
    """The steady clock the realtime mode reads, set by the test [ns]."""
    now = {'ns': 0}
    monkeypatch.setattr(follower_modes.time, 'monotonic_ns', lambda: now['ns'])
    return now


def test_realtime_commands_zero_while_the_leader_is_silent_one_line_per_loss(clock):
    follower = Follower(realtime=True, clock=clock)
    follower.leader(0, take((1.0, 0.0, 0.0)))
    restarts = follower.law.restarts
    follower.own(10 * MS, take((0.0, 0.0, 0.0)))
    assert follower.sent[-1] == Command(0.3, 0.1, 10 * MS)

    def odometry(start_ms, end_ms, leader=False):     # 100 Hz, the clock with it
        for ms in range(start_ms, end_ms, 10):
            clock['ns'] = ms * MS
            if leader:
                follower.leader(ms * MS, take((1.0, 0.0, 0.0)))
            follower.own(ms * MS, take((0.0, 0.0, 0.0)))

    odometry(600, 900)                           # leader silent for more than 0.5 s
    assert follower.sent[-1] == Command(0.0, 0.0, 890 * MS)
    assert len(follower.law.headings) == 1 + 30  # the heading follows while silent too
    odometry(900, 2500, leader=True)             # back for 1.6 s
    assert follower.law.restarts == restarts + 1      # the estimator (7) starts over
    assert follower.sent[-1] == Command(0.3, 0.1, 2490 * MS)
    odometry(3100, 3300)                         # silent again
    lost = [line for line in follower.lines if 'no leader pose for more than 0.5 s' in line]
    back = [line for line in follower.lines if 'leader pose again, resuming' in line]
    assert len(lost) == 2 and len(back) == 1     # one line per loss, one per return


def test_realtime_estimates_over_the_interval_that_passed_within_half_and_ten_tau(clock):
    follower = Follower(realtime=True)
    follower.leader(0, take((1.0, 0.0, 0.0)))
    for stamp in (0, 2 * MS, 30 * MS, 500 * MS):
        follower.own(stamp, take((0.0, 0.0, 0.0)))
    assert [a[2] for a in follower.law.asked] == [None, 0.005, 0.028, 0.1]
    assert [c.stamp for c in follower.sent] == [0, 2 * MS, 30 * MS, 500 * MS]


def test_realtime_jump_restarts_the_estimator_with_one_line(clock):
    follower = Follower(realtime=True)
    follower.leader(0, take((1.0, 0.0, 0.0)))
    before = follower.law.restarts
    follower.own(10 * MS, jump((5.0, 5.0, 0.0)))
    follower.own(20 * MS, jump((5.0, 5.0, 0.0)))
    assert follower.law.restarts == before + 2
    assert sum('odometry jumped' in line for line in follower.lines) == 1
