"""Checks on everything a node receives from the network: poses, commands, clock ticks.

Pure and rclpy-free, so that every node applies the same rules and the unit tests drive them
without a ROS graph. A value that fails is refused (never integrated, never used) and counted
by the caller.

- :func:`pose_problem` / :func:`command_problem` / :func:`stamp_problem`: why a received value
  cannot be used (``None`` when it can).
- :class:`StateEcho`: which commands answer this robot's own state (one command source per
  robot, see the class).
- :class:`AnswerDelays`: how long after its state a command came, as a watcher received both.
- :class:`PoseGate`: one pose stream out of several publishers of the same topic.
- :class:`Episodes`: one log line when a condition starts and one when it has been clear for a
  while, however the condition flaps in between.
"""
from __future__ import annotations

import math
import time
from collections import OrderedDict
from dataclasses import dataclass, field
from enum import Enum
from typing import Callable, Dict, Optional

from formation_control.core._jit import jitable
from formation_control.core.pose import Pose
from formation_control.core.inputs.stamps import NS_PER_S
from formation_control.core.control.kinematics import implausible_motion


#: A received position farther than this from the origin [m] is refused as garbage.
ABSURD_POSITION = 1e6
#: A received command beyond this many times the wheel limits of (3) is refused as garbage.
ABSURD_FACTOR = 100.0
#: A quaternion whose norm is off by more than this is refused.
QUATERNION_TOLERANCE = 1e-3


@jitable
def stamp_usable(stamp_ns: int) -> bool:
    """A header stamp [ns] that can be a time of this run (not negative)."""
    return stamp_ns >= 0


def stamp_problem(stamp_ns: int) -> Optional[str]:
    """Why a header stamp [ns] cannot be a time of this run (negative), else None."""
    if not stamp_usable(stamp_ns):
        return f'negative stamp {stamp_ns / NS_PER_S:.9g} s'
    return None


@jitable
def pose_usable(x: float, y: float, qx: float, qy: float, qz: float, qw: float) -> bool:
    """A received planar pose (position [m], orientation quaternion) that can be used: finite,
    within :data:`ABSURD_POSITION`, a quaternion of unit norm (see :func:`pose_problem`)."""
    # on every received pose: one comparison chain (a NaN fails every comparison, an inf the
    # bounds) instead of a generator over six isfinite calls
    square = qx * qx + qy * qy + qz * qz + qw * qw
    return (-ABSURD_POSITION <= x <= ABSURD_POSITION
            and -ABSURD_POSITION <= y <= ABSURD_POSITION
            and (1.0 - QUATERNION_TOLERANCE) ** 2 <= square <= (1.0 + QUATERNION_TOLERANCE) ** 2)


def pose_problem(x: float, y: float, qx: float, qy: float, qz: float,
                 qw: float) -> Optional[str]:
    """Why a received planar pose (position [m], orientation quaternion) cannot be used:
    a non-finite value, a position beyond :data:`ABSURD_POSITION`, a quaternion not of unit
    norm; None when it can."""
    if pose_usable(x, y, qx, qy, qz, qw):
        return None
    square = qx * qx + qy * qy + qz * qz + qw * qw
    if not all(math.isfinite(v) for v in (x, y, qx, qy, qz, qw)):
        return 'not finite'
    if max(abs(x), abs(y)) > ABSURD_POSITION:
        return f'position beyond {ABSURD_POSITION:g} m'
    norm = math.sqrt(square)
    if abs(norm - 1.0) > QUATERNION_TOLERANCE:
        return f'quaternion of norm {norm:.6g}, not 1'
    return None          # at the edge of the tolerance, within it after all


@jitable
def command_usable(v: float, omega: float, v_limit: float, omega_limit: float) -> bool:
    """A received command (v [m/s], omega [rad/s]) that can be applied: finite and within
    :data:`ABSURD_FACTOR` times the wheel limits (see :func:`command_problem`)."""
    return (math.isfinite(v) and math.isfinite(omega) and abs(v) <= ABSURD_FACTOR * v_limit
            and abs(omega) <= ABSURD_FACTOR * omega_limit)


def command_problem(v: float, omega: float, v_limit: float,
                    omega_limit: float) -> Optional[str]:
    """Why a received command (v [m/s], omega [rad/s]) cannot be applied: not finite, or beyond
    :data:`ABSURD_FACTOR` times the wheel limits ``v_limit``, ``omega_limit`` of (3). A command
    within that bar but above the limits is applied through the wheel clamp (1) and flagged by
    the checker."""
    if command_usable(v, omega, v_limit, omega_limit):
        return None
    if not (math.isfinite(v) and math.isfinite(omega)):
        return 'not finite'
    if abs(v) > ABSURD_FACTOR * v_limit or abs(omega) > ABSURD_FACTOR * omega_limit:
        return f'beyond {ABSURD_FACTOR:g} x the wheel limits'
    return None


class CommandOrigin(Enum):
    """Whose command a stamped command is (:meth:`StateEcho.classify`)."""

    OWN = 'own'            # the first answer to one of the robot's recent states
    REPEAT = 'repeat'      # a state answered already (a lockstep resend; the first one won)
    EARLY = 'early'        # newer than every state so far (its state may still come)
    FOREIGN = 'foreign'    # answers none of the robot's states: another publisher's


class PoseVerdict(Enum):
    """What a pose stream does with a received pose (:meth:`PoseGate.offer`)."""

    TAKE = 'take'          # the next pose of the stream
    JUMP = 'jump'          # taken, but it moved more than the robot can (a restart)
    STALE = 'stale'        # not newer than the last one while several publish: dropped
    FOREIGN = 'foreign'    # out of reach while several publish: another publisher's, dropped

    @property
    def taken(self) -> bool:
        """The pose is used."""
        return self in (PoseVerdict.TAKE, PoseVerdict.JUMP)


class StateEcho:
    """One command source per robot: a command must answer a state the robot published.

    The formation's ``follower_controller`` stamps every command with the stamp of the odometry
    it answers (lockstep: t_k of the step; realtime: the odometry stamp), so the robot knows its
    own controller's commands from anyone else's on the same topic without trusting a node
    name: a command is ``own`` when its stamp is one of the last ``window`` state stamps and the
    first to answer it, ``repeat`` when that state was answered already (a lockstep resend, or a
    second publisher answering the same state: the first one won), ``early`` when it is newer
    than every state published so far (a command cannot answer the future), ``foreign``
    otherwise. Memory is bounded by ``window``.
    """

    def __init__(self, window: int = 128) -> None:
        self.window = window
        self._states: 'OrderedDict[int, bool]' = OrderedDict()   # stamp -> answered
        self.newest = -1

    def __len__(self) -> int:
        """How many states it remembers (at most ``window``)."""
        return len(self._states)

    def published(self, stamp_ns: int) -> None:
        """The robot published (or received, for a watcher) its state stamped ``stamp_ns``."""
        if stamp_ns in self._states:
            return
        self._states[stamp_ns] = False
        if stamp_ns > self.newest:
            self.newest = stamp_ns
        if len(self._states) > self.window:           # one in, at most one out
            self._states.popitem(last=False)

    def classify(self, stamp_ns: int) -> 'CommandOrigin':
        """Whose command a command stamped ``stamp_ns`` is (see the class)."""
        answered = self._states.get(stamp_ns)
        if answered is None:
            return CommandOrigin.EARLY if stamp_ns > self.newest else CommandOrigin.FOREIGN
        if answered:
            return CommandOrigin.REPEAT
        self._states[stamp_ns] = True
        return CommandOrigin.OWN


class AnswerDelays:
    """How long after a robot's state its command came, both as one watcher received them
    (the checker's clock, whatever the robots' clocks say): the state-to-command round trip
    through the controller. Realtime, a command that comes more than ``late_after`` [s] (one
    tau) after its state comes after the robot has stepped on with the command before: a
    machine short of CPU keeps its rates while its commands come late, and the formation
    error grows. The first command to answer a state is timed (a repeat or a second publisher
    is not); a command with no state received is not. Memory is bounded by ``window``."""

    def __init__(self, late_after: float, window: int = 128) -> None:
        self.late_after = late_after
        self.window = window
        self._arrived: 'OrderedDict[int, float]' = OrderedDict()   # stamp -> arrival [s]
        self.timed = 0              # commands timed
        self.late = 0               # of them, more than late_after after their state
        self.longest = 0.0          # the longest delay [s]

    def state(self, stamp_ns: int, arrived: float) -> None:
        """A state stamped ``stamp_ns`` was received at ``arrived`` [s] (any clock, the same
        for the commands); a stamp seen before keeps its first arrival."""
        if stamp_ns in self._arrived:
            return
        self._arrived[stamp_ns] = arrived
        if len(self._arrived) > self.window:          # one in, at most one out
            self._arrived.popitem(last=False)

    def command(self, stamp_ns: int, arrived: float) -> Optional[float]:
        """A command stamped ``stamp_ns`` (that of the state it answers) was received at
        ``arrived`` [s]: its delay [s], or None when it answers no state still remembered
        or one answered before."""
        state = self._arrived.pop(stamp_ns, None)
        if state is None:
            return None
        delay = max(arrived - state, 0.0)
        self.timed += 1
        self.late += delay > self.late_after
        self.longest = max(self.longest, delay)
        return delay


@jitable
def stream_motion(last: Pose, last_stamp: int, pose: Pose, stamp_ns: int, v_max: float,
                  omega_max: float) -> tuple[float, bool]:
    """(dt [s], jumped) from the last pose of a stream (stamped ``last_stamp`` [ns]) to
    ``pose`` (stamped ``stamp_ns``): jumped when it goes back in time or moved more than the
    robot can (:func:`implausible_motion`)."""
    dt = (stamp_ns - last_stamp) / NS_PER_S
    return dt, dt < 0.0 or implausible_motion(last, pose, dt, v_max, omega_max)


@dataclass
class PoseGate:
    """One pose stream out of the publishers of a topic.

    A pose is taken when it is newer than the last one taken and, while more than one
    publisher is on the topic, reachable from it within twice the robot's limits (see
    :func:`implausible_motion`): a second publisher elsewhere (a foreign node, another
    formation) is dropped, not obeyed. With a single publisher a jump is taken (a restarted
    node, a relocalisation) and reported as ``jump``, so the estimator (7) can restart.
    """

    v_max: float
    omega_max: float
    last: Optional[Pose] = None
    last_stamp: int = -1

    def offer(self, pose: Pose, stamp_ns: int, publishers: Callable[[], int]) -> 'PoseVerdict':
        """What to do with ``pose`` (see :class:`PoseVerdict`). ``publishers()`` counts the
        topic's publishers now; it is asked only when a pose is not plainly the next one."""
        if self.last is None:
            self.last, self.last_stamp = pose, stamp_ns
            return PoseVerdict.TAKE
        dt, jumped = stream_motion(self.last, self.last_stamp, pose, stamp_ns, self.v_max,
                                   self.omega_max)
        if (jumped or dt == 0.0) and publishers() > 1:
            return PoseVerdict.FOREIGN if jumped else PoseVerdict.STALE
        self.last, self.last_stamp = pose, stamp_ns
        return PoseVerdict.JUMP if jumped else PoseVerdict.TAKE

    def reset(self) -> None:
        """Forget the stream (its publisher is gone)."""
        self.last, self.last_stamp = None, -1


@dataclass
class Episode:
    """One stretch of a condition: first and last time [s], how often it was seen."""

    start: float
    last: float
    count: int = 1
    detail: str = ''


@dataclass
class Episodes:
    """One log line when a condition starts, one when it has been clear for ``quiet`` seconds.

    ``now`` is a clock [s] (default: the monotonic clock). Interleaved good and bad input (a
    foreign node publishing garbage beside a good publisher) keeps one episode open instead of
    a line per message; the closing line says how often it was seen.
    """

    quiet: float = 1.0
    now: Callable[[], float] = time.monotonic
    active: Dict[str, Episode] = field(default_factory=dict)
    total: Dict[str, int] = field(default_factory=dict)

    def seen(self, key: str, detail: str = '') -> bool:
        """The condition ``key`` holds now; True when this starts an episode (log it)."""
        t = self.now()
        self.total[key] = self.total.get(key, 0) + 1
        episode = self.active.get(key)
        if episode is not None:
            episode.last = t
            episode.count += 1
            return False
        self.active[key] = Episode(t, t, 1, detail)
        return True

    def clear(self, key: str) -> Optional[Episode]:
        """The condition ``key`` does not hold now; the episode when this ends it (log it):
        only after ``quiet`` seconds without it."""
        episode = self.active.get(key)
        if episode is None or self.now() - episode.last < self.quiet:
            return None
        return self.active.pop(key)

    def is_active(self, key: str) -> bool:
        """True while an episode of ``key`` is open."""
        return key in self.active
