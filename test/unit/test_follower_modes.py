"""The follower's time modes (nodes/follower/strategies.py) driven by a stand-in follower: no ROS
graph, no node."""
import pytest

from formation_control.core.control.leader_predictor import LeaderPredictor
from formation_control.core.inputs.received import PoseVerdict
from formation_control.nodes.follower import strategies as follower_modes
from formation_control.nodes.follower.pose_checks import CheckedPose
from formation_control.nodes.follower.strategies import LockstepMode, RealtimeMode
from formation_control.nodes.plumbing.logs import OnceLogger

MS = 1_000_000
TAU_NS = 10 * MS


def take(pose):
    """A pose that passed the follower's check as the next of its stream."""
    return CheckedPose(pose, PoseVerdict.TAKE)


def jump(pose):
    """A pose that passed the check but moved more than the robot can."""
    return CheckedPose(pose, PoseVerdict.JUMP)


class StandIn:
    """What a mode uses of the follower: records every command and restart."""

    name = 'robot1'
    neighbours = None

    def __init__(self):
        self.lines = []
        self.log = OnceLogger(self.lines.append)       # an episode ends after 1 s without it
        self.sent = []          # (v, omega, stamp)
        self.resent = []
        self.restarts = 0
        self.asked = []         # (leader, own, dt) of every command computed

    def info(self, line):
        self.lines.append(line)

    def own_pose(self, raw):
        return raw

    def command(self, leader, own, dt=None):
        self.asked.append((leader, own, dt))
        return 0.3, 0.1

    def filtered(self, v, omega, own, rows, count):
        raise AssertionError('no neighbours here')

    def send(self, v, omega, stamp):
        self.sent.append((v, omega, stamp))
        return ('published', stamp)

    def resend(self, published):
        self.resent.append(published)

    def restart_estimator(self):
        self.restarts += 1


def test_lockstep_computes_a_step_once_both_inputs_are_here_and_resends_on_a_repeat():
    follower = StandIn()
    mode = LockstepMode(follower, TAU_NS)
    mode.take_own(0, take((0.0, 0.0, 0.0)))
    assert follower.sent == []                       # the leader pose of t_0 is missing
    mode.take_leader(0, take((1.0, 0.0, 0.0)))
    assert follower.sent == [(0.3, 0.1, 0)]
    mode.take_own(0, take((0.0, 0.0, 0.0)))        # a repeated tick: the same answer again
    assert follower.resent == [('published', 0)] and len(follower.sent) == 1
    mode.take_leader(TAU_NS, take((1.01, 0.0, 0.0)))
    mode.take_own(TAU_NS, take((0.003, 0.0, 0.0)))
    assert [s[2] for s in follower.sent] == [0, TAU_NS]
    assert follower.asked[1][:2] == ((1.01, 0.0, 0.0), (0.003, 0.0, 0.0))


def test_lockstep_joins_a_run_in_progress_and_says_so():
    follower = StandIn()
    mode = LockstepMode(follower, TAU_NS)
    mode.take_leader(500 * TAU_NS, take((1.0, 0.0, 0.0)))
    mode.take_own(500 * TAU_NS, take((0.0, 0.0, 0.0)))
    assert follower.sent == [(0.3, 0.1, 500 * TAU_NS)]
    assert any('joining the lockstep run at step 500' in line for line in follower.lines)


@pytest.fixture
def clock(monkeypatch):
    """The steady clock the realtime mode reads, set by the test [ns]."""
    now = {'ns': 0}
    monkeypatch.setattr(follower_modes.time, 'monotonic_ns', lambda: now['ns'])
    return now


def _realtime(follower):
    predictor = LeaderPredictor(v_max=0.5, omega_max=2.0, tau=0.01, timeout=0.5)
    return RealtimeMode(follower, predictor, tau=0.01, leader_timeout=0.5)


def test_realtime_commands_zero_while_the_leader_is_silent_one_line_per_loss(clock):
    follower = StandIn()
    follower.log.episodes.now = lambda: clock['ns'] / 1e9     # the log's quiet time too
    mode = _realtime(follower)
    mode.take_leader(0, take((1.0, 0.0, 0.0)))
    restarts = follower.restarts
    mode.take_own(10 * MS, take((0.0, 0.0, 0.0)))
    assert follower.sent[-1] == (0.3, 0.1, 10 * MS)

    def odometry(start_ms, end_ms, leader=False):     # 100 Hz, the clock with it
        for ms in range(start_ms, end_ms, 10):
            clock['ns'] = ms * MS
            if leader:
                mode.take_leader(ms * MS, take((1.0, 0.0, 0.0)))
            mode.take_own(ms * MS, take((0.0, 0.0, 0.0)))

    odometry(600, 900)                           # leader silent for more than 0.5 s
    assert follower.sent[-1] == (0.0, 0.0, 890 * MS)
    odometry(900, 2500, leader=True)             # back for 1.6 s
    assert follower.restarts == restarts + 1          # the estimator (7) starts over
    assert follower.sent[-1] == (0.3, 0.1, 2490 * MS)
    odometry(3100, 3300)                         # silent again
    lost = [line for line in follower.lines if 'no leader pose for more than 0.5 s' in line]
    back = [line for line in follower.lines if 'leader pose again, resuming' in line]
    assert len(lost) == 2 and len(back) == 1     # one line per loss, one per return


def test_realtime_estimates_over_the_interval_that_passed_within_half_and_ten_tau(clock):
    follower = StandIn()
    mode = _realtime(follower)
    mode.take_leader(0, take((1.0, 0.0, 0.0)))
    for stamp in (0, 2 * MS, 30 * MS, 500 * MS):
        mode.take_own(stamp * 1, take((0.0, 0.0, 0.0)))
    assert [a[2] for a in follower.asked] == [None, 0.005, 0.028, 0.1]


def test_realtime_jump_restarts_the_estimator_with_one_line(clock):
    follower = StandIn()
    mode = _realtime(follower)
    mode.take_leader(0, take((1.0, 0.0, 0.0)))
    before = follower.restarts
    mode.take_own(10 * MS, jump((5.0, 5.0, 0.0)))
    mode.take_own(20 * MS, jump((5.0, 5.0, 0.0)))
    assert follower.restarts == before + 2
    assert sum('odometry jumped' in line for line in follower.lines) == 1
