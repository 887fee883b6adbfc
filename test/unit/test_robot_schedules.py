"""robot_sim's schedules (nodes/robot_sim/schedules.py): the steps each returns for the commands
and ticks it takes. No ROS graph, no node."""
from formation_control.nodes.plumbing.logs import OnceLogger
from formation_control.nodes.robot_sim.schedules import (LockstepSteps, MAX_REALTIME_STEP,
                                                         RealtimeSteps, Step)

MS = 1_000_000
TAU = 0.01
TAU_NS = 10 * MS


def test_lockstep_steps_once_the_tick_and_the_command_of_the_step_are_here():
    lines = []
    steps = LockstepSteps('robot1', TAU, TAU_NS, OnceLogger(lines.append))
    assert list(steps.take_tick(0)) == [Step(None, TAU, 0)]          # the start, published again
    assert list(steps.take_command((0.2, 0.1), 0)) == []             # the clock is not ahead yet
    assert list(steps.take_tick(TAU_NS)) == [Step((0.2, 0.1), TAU, TAU_NS)]
    assert list(steps.take_command((0.3, 0.0), 0)) == []             # a resend of step 0: too late
    assert list(steps.take_command((0.4, 0.0), 5 * TAU_NS)) == []    # not the current step
    assert steps.pending == {}
    # the command of step 1 before its tick is held; the tick then takes the step
    assert list(steps.take_command((0.5, -0.1), TAU_NS)) == []
    assert list(steps.take_command((0.6, 0.0), TAU_NS)) == []        # the first one wins
    assert list(steps.take_tick(TAU_NS)) == [Step(None, TAU, TAU_NS)]  # a nudge of step 1 ...
    assert list(steps.take_tick(2 * TAU_NS)) == [Step((0.5, -0.1), TAU, 2 * TAU_NS)]
    assert steps.step == 2 and lines == []


def test_lockstep_refuses_a_tick_that_leaps_ahead_with_one_line():
    lines = []
    steps = LockstepSteps('robot1', TAU, TAU_NS, OnceLogger(lines.append))
    steps.take_tick(0)
    assert list(steps.take_tick(7 * TAU_NS)) == [] and list(steps.take_tick(9 * TAU_NS)) == []
    assert list(steps.take_tick(0)) == [Step(None, TAU, 0)]          # the clock's own tick again
    assert len(lines) == 1 and 'refused a /clock tick at step 7' in lines[0]


def test_realtime_holds_the_newest_command_over_the_time_that_passed():
    now = {'ns': 0}
    lines = []
    steps = RealtimeSteps('robot1', TAU, 0.5, lambda: now['ns'], OnceLogger(lines.append),
                          lines.append)
    assert list(steps.take_tick(0)) == [Step(None, TAU, 0)]          # the first tick: the start
    now['ns'] = 3 * MS
    assert list(steps.take_command((0.2, 0.1), 3 * MS)) == []
    assert list(steps.take_tick(12 * MS)) == [Step((0.2, 0.1), 0.012, 12 * MS)]
    late = 12 * MS + 1000 * MS                                   # 1 s late: at most 10 tau
    assert list(steps.take_tick(late)) == [Step((0.0, 0.0), MAX_REALTIME_STEP * TAU, late)]
    assert len(lines) == 1 and 'no cmd_vel for more than 0.5 s' in lines[0]
    assert list(steps.take_tick(late - MS))[0].seconds == 0.0        # a clock step back: no motion
