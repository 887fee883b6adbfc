"""What the checker knows about each robot, and what it reports of it: the per-robot state
(commands, violation and saturation episodes, QoS events, foreign commands), its
``/diagnostics`` status, its summary entry, and the followers' separation status. Pure: no node
here, the checker (:mod:`formation_control.nodes.checker.checker`) feeds it."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional, Set, Tuple

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

from formation_control.core.reference.envelope import EnvelopeWatch
from formation_control.core.inputs.episodes import Episode, EpisodeTracker, LimitSummary
from formation_control.core.inputs.received import AnswerDelays, StateEcho
from formation_control.core.control.separation import SeparationReport


@dataclass
class RobotWatch:
    """What the checker knows about one robot."""

    name: str
    omega_max: float
    position: Tuple[float, float] = (math.nan, math.nan)
    yaw: float = 0.0
    commands: int = 0
    max_abs_omega_cmd: float = 0.0
    max_abs_v_cmd: float = 0.0
    violation_steps: List[int] = field(default_factory=list)
    violation_track: EpisodeTracker = field(default_factory=EpisodeTracker)
    saturation_steps: int = 0
    saturation_track: EpisodeTracker = field(default_factory=EpisodeTracker)
    refused: int = 0
    last_stamp: int = -1
    restarts: List[Dict[str, Any]] = field(default_factory=list)
    deadline_misses: int = 0          # requested deadline missed while a publisher was there
    liveliness_lost: int = 0          # publishers that lost their liveliness
    heard: Set[str] = field(default_factory=set)        # topics with at least one message
    silent: Set[str] = field(default_factory=set)       # deadline missed, nothing since
    not_alive: Dict[str, int] = field(default_factory=dict)   # topic -> publishers not alive
    reported: Dict[str, Tuple[float, int]] = field(default_factory=dict)   # last log, misses
    # which commands answer its state; a deep window: the checker may read one topic far
    # behind another on a loaded machine, and its own commands must never look foreign
    echo: StateEcho = field(default_factory=lambda: StateEcho(window=8192))
    early: List[Tuple[float, float, int, float]] = field(default_factory=list)  # (v, w, stamp, t)
    foreign_commands: int = 0         # commands that answer none of the robot's states
    #: commands answering a state that never reached the checker (lost on the way) while
    #: only the robot's own controller published: judged as the robot's own
    commands_without_state: int = 0
    foreign_max_abs_omega: float = 0.0
    foreign_over_omega_max: int = 0
    non_finite_commands: int = 0      # own commands with a NaN or inf: violations
    refused_states: int = 0           # odometry with a bad field
    unplaced_states: int = 0          # pose_source tf: odometry with no chain into the world
    states: int = 0                   # odometry messages used
    #: the stamps [ns] of the first and the newest state, and how many rising stamps between
    #: (the rate the robot really published at: below 1 / tau on a machine short of CPU)
    first_state_stamp: int = -1
    newest_state_stamp: int = -1
    state_stamps: int = 0
    #: the positions [m] of the newest states by stamp [ns] (a lockstep command's violation
    #: is placed at the state it answers, whatever came in between)
    position_at: Dict[int, Tuple[float, float]] = field(default_factory=dict)
    #: every own command over w_max: (stamp [ns] or -1, x [m], y [m], |omega| [rad/s])
    violation_points: List[Tuple[int, float, float, float]] = field(default_factory=list)
    #: realtime: how long after its state each command came, at the checker (lockstep: None,
    #: a step waits for every command)
    delays: Optional[AnswerDelays] = None

    def placed(self, stamp: int, x: float, y: float) -> None:
        """The robot's position at a state of ``stamp`` [ns] (the newest POSITIONS_KEPT)."""
        self.position = (x, y)
        self.position_at[stamp] = (x, y)
        if len(self.position_at) > POSITIONS_KEPT:          # one in, at most one out
            del self.position_at[next(iter(self.position_at))]

    def where(self, stamp: Optional[int]) -> Tuple[float, float]:
        """The position at the state of ``stamp``, else the newest one."""
        return self.position if stamp is None else self.position_at.get(stamp, self.position)

    def violation_marks(self, before: int, step_ns: int) -> List[Tuple[float, float, float]]:
        """The violation episodes of the commands stamped before ``before`` [ns], from the
        points: (x, y of the first command, peak |omega|); consecutive stamps (``step_ns``
        apart) are one episode."""
        out: List[Tuple[float, float, float]] = []
        previous = None
        for stamp, x, y, peak in self.violation_points:
            if stamp >= before:
                break
            if previous is not None and abs(stamp - previous - step_ns) < step_ns // 2:
                ex, ey, top = out[-1]
                out[-1] = (ex, ey, max(top, peak))
            else:
                out.append((x, y, peak))
            previous = stamp
        return out

    def stamped_state(self, stamp: int) -> None:
        """A valid state stamped ``stamp`` [ns]; one stamped as before or earlier (a repeated
        lockstep tick) is not counted again."""
        if stamp <= self.newest_state_stamp:
            return
        if self.first_state_stamp < 0:
            self.first_state_stamp = stamp
        self.newest_state_stamp = stamp
        self.state_stamps += 1

    @property
    def state_rate(self) -> Optional[float]:
        """States per second of stamped time [Hz]; None before the second one."""
        span = self.newest_state_stamp - self.first_state_stamp
        if self.state_stamps < 2 or span <= 0:
            return None
        return (self.state_stamps - 1) * 1e9 / span

    @property
    def violations(self) -> List[Episode]:
        """Episodes of |omega_cmd| > w_max."""
        return self.violation_track.episodes

    @property
    def in_violation(self) -> bool:
        """The newest command exceeds w_max."""
        return self.violation_track.active

    @property
    def saturations(self) -> List[Episode]:
        """Episodes of a command beyond the wheel limit."""
        return self.saturation_track.episodes


#: Positions kept by stamp per robot.
POSITIONS_KEPT = 64
#: This package's replay node plays a recorded run back: not a foreign publisher.
REPLAY_NODE = '/replay'
#: At most this many violation markers (the newest).
MAX_VIOLATION_MARKERS = 500
#: How long a command newer than every state seen waits for that state [s] before it is
#: taken as the robot's own (a violation is never hidden for want of a state).
EARLY_WAIT = 0.5
#: Topics whose publishers are looked up per 0.2 s tick (all of them up to 11 followers; in a
#: larger formation each one every len / WATCH_PER_TICK ticks).
WATCH_PER_TICK = 24
#: At most this many commands wait for their state per robot.
EARLY_LIMIT = 256


#: At most one deadline warning per topic in this many seconds [s] (the rest are counted).
DEADLINE_REPORT_PERIOD = 10.0


def robot_status(watch: RobotWatch, foreign: List[str], deadline: float) -> DiagnosticStatus:
    """``checker: <robot>``: ERROR while or after w_max was exceeded or while a foreign
    publisher is on its topics, WARN for a silent or dead publisher (``deadline`` [s]) or after
    wheel saturation, else OK; with the robot's counters as values."""
    status = DiagnosticStatus()
    status.name = f'checker: {watch.name}'     # diagnostic_updater's 'node: task'
    status.hardware_id = watch.name
    silent = sorted(watch.silent)
    dead = sorted(t for t, n in watch.not_alive.items() if n > 0)
    if watch.violations:
        status.level = DiagnosticStatus.ERROR
        status.message = (f'{len(watch.violations)} w_max violation episode(s)'
                          + (' (now)' if watch.in_violation else ''))
    elif foreign or watch.foreign_commands:
        status.level = DiagnosticStatus.ERROR
        status.message = (f'foreign publisher(s): {", ".join(foreign) or "unnamed"}; '
                          f'{watch.foreign_commands} foreign command(s) dropped')
    elif silent or dead:
        status.level = DiagnosticStatus.WARN
        status.message = '; '.join(
            [f'no {t} within the {deadline:g} s deadline' for t in silent]
            + [f'publisher of {t} not alive' for t in dead])
    elif watch.saturations:
        status.level = DiagnosticStatus.WARN
        status.message = f'{len(watch.saturations)} wheel saturation episode(s)'
    else:
        status.level = DiagnosticStatus.OK
        status.message = 'within limits'
    status.values = [KeyValue(key=k, value=str(v)) for k, v in (
        ('commands', watch.commands),
        ('max_abs_omega_cmd', f'{watch.max_abs_omega_cmd:.6g}'),
        ('omega_max', f'{watch.omega_max:g}'),
        ('violation_steps', len(watch.violation_steps)),
        ('violation_episodes', len(watch.violations)),
        ('saturation_steps', watch.saturation_steps),
        ('refused_commands', watch.refused),
        ('restarts', len(watch.restarts)),
        ('deadline_misses', watch.deadline_misses),
        ('liveliness_lost', watch.liveliness_lost),
        ('foreign_commands', watch.foreign_commands),
        ('commands_without_state', watch.commands_without_state),
        ('refused_states', watch.refused_states),
        ('unplaced_states', watch.unplaced_states),
        ('late_commands', watch.delays.late if watch.delays is not None else 0))]
    return status


def separation_status(report: SeparationReport) -> DiagnosticStatus:
    """``checker: separation``: ERROR once two followers came closer than 2 r."""
    closest = report.closest
    status = DiagnosticStatus()
    status.name = 'checker: separation'
    status.hardware_id = 'formation'
    if closest is None:
        status.level = DiagnosticStatus.OK
        status.message = 'no follower pair reported yet'
    elif report.episodes:
        status.level = DiagnosticStatus.ERROR
        status.message = (f'{report.episodes} contact episode(s) below 2 r = '
                          f'{report.contact:g} m')
    else:
        status.level = DiagnosticStatus.OK
        status.message = f'never below 2 r = {report.contact:g} m'
    values = [('contact_distance', f'{report.contact:g}'),
              ('contact_episodes', str(report.episodes))]
    if closest is not None:
        values += [('minimum_separation', f'{closest.minimum:.6g}'),
                   ('closest_pair', f'{closest.a} {closest.b}'),
                   ('time_of_minimum', f'{closest.time:.6g}')]
    status.values = [KeyValue(key=k, value=v) for k, v in values]
    return status


def robot_summary(watch: RobotWatch) -> Dict[str, Any]:
    """The robot's entry of the checker's summary (``summary_path``)."""
    limits = LimitSummary(watch.omega_max, watch.max_abs_omega_cmd,
                          len(watch.violation_steps), watch.violations, watch.saturation_steps)
    return {
        **limits.to_dict(),
        'commands': watch.commands,
        'max_abs_v_cmd': watch.max_abs_v_cmd,
        'violation_step_indices': watch.violation_steps,
        'wheel_saturation_episodes': len(watch.saturations),
        'refused_commands': watch.refused,
        'restarts': watch.restarts,
        'deadline_misses': watch.deadline_misses,
        'liveliness_lost': watch.liveliness_lost,
        'non_finite_commands': watch.non_finite_commands,
        'foreign_commands': watch.foreign_commands,
        'foreign_max_abs_omega': watch.foreign_max_abs_omega,
        'foreign_over_omega_max': watch.foreign_over_omega_max,
        'commands_without_state': watch.commands_without_state,
        'refused_states': watch.refused_states,
        'unplaced_states': watch.unplaced_states,
        'state_rate': watch.state_rate,
        # realtime: commands timed against their state's arrival, those later than one tau,
        # and the longest delay [s] (lockstep: 0, 0, None)
        'timed_commands': watch.delays.timed if watch.delays is not None else 0,
        'late_commands': watch.delays.late if watch.delays is not None else 0,
        'max_command_delay': (watch.delays.longest if watch.delays is not None
                              and watch.delays.timed else None),
    }


def summary_line(name: str, r: Dict[str, Any]) -> str:
    """One log line of a robot's summary entry ``r``."""
    return (f'summary {name}: {r["commands"]} commands, max |omega_cmd| '
            f'{r["max_abs_omega_cmd"]:.3f} rad/s, {r["omega_violation_steps"]} w_max '
            f'violation steps in {r["omega_violation_episodes"]} episodes, '
            f'{r["wheel_saturation_steps"]} wheel-saturated steps'
            + (f', {r["foreign_commands"]} foreign commands (peak |omega| '
               f'{r["foreign_max_abs_omega"]:.3f} rad/s)' if r['foreign_commands'] else ''))


def envelope_status(watch: EnvelopeWatch) -> DiagnosticStatus:
    """``checker: leader envelope`` (a robot leader, trajectory.type external): WARN while or
    after the leader went faster than max_speed or turned tighter than min_turn_radius."""
    status = DiagnosticStatus()
    status.name = 'checker: leader envelope'
    status.hardware_id = 'formation'
    episodes = len(watch.episodes)
    status.level = DiagnosticStatus.WARN if episodes else DiagnosticStatus.OK
    status.message = (('outside its envelope now' if watch.outside else
                       f'{episodes} episode(s) outside its envelope')
                      + ": the formation's guarantees do not hold there" if episodes else
                      f'within {watch.max_speed:g} m/s and turns >= {watch.min_turn_radius:g} m')
    values = [('max_speed', f'{watch.max_speed:g}'),
              ('min_turn_radius', f'{watch.min_turn_radius:g}'),
              ('max_seen_speed', f'{watch.max_seen_speed:.6g}'),
              ('min_seen_radius', f'{watch.min_seen_radius:.6g}'),
              ('episodes', str(episodes))]
    status.values = [KeyValue(key=k, value=v) for k, v in values]
    return status
