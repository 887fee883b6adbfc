"""The follower's time modes without a ROS graph: the lockstep inbox, the realtime leader
predictor, and a run-time slot change."""
import math

import pytest
from numpy.testing import assert_allclose

from formation_control.core.control.slots import changed_slot
from formation_control.core.control.kinematics import unicycle_step
from formation_control.core.control.leader_predictor import LeaderPredictor
from formation_control.core.inputs.lockstep_inbox import LockstepInbox
from formation_control.core.control.neighbours import NeighbourPoses
from formation_control.core.config.scenario import Slot

MS = 1_000_000      # ns


def test_inbox_computes_a_step_once_leader_and_own_pose_are_here_in_order():
    inbox = LockstepInbox()
    assert inbox.offer_own(0, (1.0, 0.0, 0.0)) is None
    assert inbox.ready() is None                          # the leader pose is missing
    assert inbox.offer_leader(1, (9.0, 9.0, 9.0)) is None  # a later step: not kept
    assert inbox.offer_leader(0, (0.0, 0.0, 0.0)) is None
    assert inbox.offer_leader(0, (5.0, 5.0, 5.0)) is None  # the first one wins
    assert inbox.ready() == (0, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0))
    inbox.sent(0, b'command 0')
    assert inbox.next_step == 1 and inbox.ready() is None
    # a repeated tick of step 0 (the clock's nudge): the same message again
    assert inbox.offer_leader(0, (0.0, 0.0, 0.0)) == b'command 0'
    assert inbox.offer_own(0, (1.0, 0.0, 0.0)) == b'command 0'
    assert inbox.offer_own(7, (1.0, 0.0, 0.0)) is None     # nothing for other steps


def test_inbox_joins_a_run_at_its_current_step_only_when_fresh():
    inbox = LockstepInbox()
    assert inbox.join_at(500) and inbox.next_step == 500
    inbox.offer_leader(500, (0.0, 0.0, 0.0))
    assert not inbox.join_at(900)                         # holds step 500's leader pose
    inbox.offer_own(500, (1.0, 0.0, 0.0))
    step = inbox.ready()
    assert step is not None and step[0] == 500
    inbox.sent(500, 'x')
    assert not inbox.join_at(900)                         # it has answered a step


def test_inbox_with_neighbours_waits_for_every_one():
    inbox = LockstepInbox(NeighbourPoses(['a', 'b'], speed=1.0, timeout=1.0))
    inbox.offer_leader(0, (0.0, 0.0, 0.0))
    inbox.offer_own(0, (1.0, 0.0, 0.0))
    inbox.offer_neighbour('a', 0, (2.0, 0.0, 0.0))
    assert inbox.ready() is None
    inbox.offer_neighbour('b', 0, (3.0, 0.0, 0.0))
    assert inbox.ready() is not None


def test_predictor_carries_the_leader_forward_with_its_twist():
    predictor = LeaderPredictor(v_max=0.5, omega_max=2.0, tau=0.01, timeout=0.5)
    assert predictor.stale(0) and predictor.pose is None
    assert not predictor.offer((0.0, 0.0, 0.0), 100 * MS, now=0)
    assert predictor.at(130 * MS) == (0.0, 0.0, 0.0)      # no twist from one pose
    # 0.3 m/s, 0.5 rad/s over 10 ms
    second = unicycle_step(0.0, 0.0, 0.0, 0.3, 0.5, 0.01)
    assert not predictor.offer(second, 110 * MS, now=10 * MS)
    assert_allclose(predictor.twist, (0.3, 0.5), rtol=1e-4)
    v, w = predictor.twist
    assert_allclose(predictor.at(140 * MS), unicycle_step(*second, v, w, 0.03))
    # never more than 10 tau ahead, never back
    assert_allclose(predictor.at(10_000 * MS), unicycle_step(*second, v, w, 0.1))
    assert predictor.at(0) == second
    # an implausible twist (a jump) is not taken
    predictor.offer((50.0, 0.0, 0.0), 120 * MS, now=20 * MS)
    assert_allclose(predictor.twist, (v, w))


def test_predictor_stale_after_the_timeout_and_says_when_the_leader_returns():
    predictor = LeaderPredictor(v_max=0.5, omega_max=2.0, tau=0.01, timeout=0.5)
    predictor.offer((0.0, 0.0, 0.0), 0, now=0)
    assert not predictor.stale(400 * MS) and predictor.stale(600 * MS)
    assert predictor.offer((0.0, 0.0, 0.0), 700 * MS, now=700 * MS)    # back: restart (7)
    assert not predictor.offer((0.0, 0.0, 0.0), 710 * MS, now=710 * MS)


@pytest.mark.parametrize('changes, expected', [
    ([('slot_radius', 3.0)], Slot(3.0, 0.5)),
    ([('slot_angle', -1.0)], Slot(2.0, -1.0)),
    ([('slot_offset', [0.0, 2.0])], Slot(2.0, math.pi / 2)),
    ([('use_sim_time', True)], None),
])
def test_slot_change(changes, expected):
    new = changed_slot(Slot(2.0, 0.5), changes)
    if expected is None:
        assert new is None
    else:
        assert new is not None
        assert_allclose((new.radius, new.angle), (expected.radius, expected.angle))


def test_each_time_mode_says_what_it_means_and_only_its_option_names_it():
    """One TimeMode per mode: the option's values, and no node module compares a mode's name
    (the names stand only where the modes are defined and the option is declared)."""
    import re
    from pathlib import Path
    from formation_control.core.options.shared_options import TIME_MODE
    from formation_control.core.time_mode import LOCKSTEP, REALTIME, TIME_MODES, time_mode
    assert set(TIME_MODE.choices) == set(TIME_MODES) == {'realtime', 'lockstep'}
    assert time_mode('lockstep') is LOCKSTEP and time_mode('realtime') is REALTIME
    assert LOCKSTEP.sim_time and LOCKSTEP.stepped and LOCKSTEP.needs_stamped_commands
    assert REALTIME.follows_any_command and REALTIME.best_effort_control
    assert REALTIME.rate_limited('auto') and not LOCKSTEP.rate_limited('auto')
    assert LOCKSTEP.rate_limited('on') and not REALTIME.rate_limited('off')
    with pytest.raises(ValueError, match='must be one of realtime, lockstep'):
        time_mode('fast')
    package = Path(__file__).resolve().parents[2] / 'formation_control'
    allowed = {package / 'core' / 'time_mode.py',
               package / 'core' / 'options' / 'shared_options.py'}
    named = [f'{p.relative_to(package)}:{n}' for p in sorted(package.rglob('*.py'))
             if p not in allowed
             for n, line in enumerate(p.read_text().splitlines(), 1)
             if re.search(r"""['"](lockstep|realtime)['"]""", line)]
    assert not named, named


def test_clock_now_reads_the_system_time_and_follows_a_clock_override():
    import time
    from rclpy.clock import Clock, ClockType, ROSClock
    from rclpy.time import Time
    from formation_control.nodes.plumbing.messages import ClockNow, LOOK_EVERY
    clock = ROSClock()
    now = ClockNow(clock)
    before = time.time_ns()
    read = now()
    assert before <= read <= time.time_ns()
    assert abs(clock.now().nanoseconds - read) < 50 * MS
    # /clock drives it (use_sim_time): the override is what it reads, within LOOK_EVERY calls
    clock._set_ros_time_is_active(True)
    clock.set_ros_time_override(Time(nanoseconds=5_000_000_000))
    assert ClockNow(clock)() == 5_000_000_000
    assert [now() for _ in range(LOOK_EVERY + 1)][-1] == 5_000_000_000
    # a steady clock is never the system's
    steady = ClockNow(Clock(clock_type=ClockType.STEADY_TIME))
    assert abs(steady() - time.monotonic_ns()) < 50 * MS
