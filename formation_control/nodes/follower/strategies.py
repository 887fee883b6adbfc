"""The follower's two schedules, one per time mode, chosen once at start-up: which inputs make
a command, and when. Each takes a received pose and returns the commands to publish (none, one,
or in lockstep several steps at once); the node publishes them. The command itself is the
follower's law (:class:`formation_control.core.control.follower_law.FollowerLaw`).

- :class:`LockstepSchedule`: a step's command is computed once the leader pose, the own odometry
  (and with collision avoidance every neighbour's) stamped t_k are here, steps strictly in
  order (:class:`formation_control.core.inputs.lockstep_inbox.LockstepInbox`); a repeated tick
  is answered with the same command again.
- :class:`RealtimeSchedule`: one command per odometry message, with the leader carried to its
  stamp (:class:`formation_control.core.control.leader_predictor.LeaderPredictor`); a silent
  leader makes the command zero, a leader or odometry that jumps restarts the estimator (7).
"""
from __future__ import annotations

import time
from typing import Any, Callable, List, NamedTuple, Optional, Protocol, Tuple

from formation_control.core.pose import Pose
from formation_control.core.control.controller import measured_interval
from formation_control.core.control.leader_predictor import LeaderPredictor
from formation_control.core.inputs.lockstep_inbox import LockstepInbox
from formation_control.core.control.neighbours import NeighbourPoses
from formation_control.core.inputs.received import PoseVerdict
from formation_control.core.inputs.stamps import NS_PER_S
from formation_control.nodes.follower.pose_checks import CheckedPose
from formation_control.nodes.plumbing.logs import OnceLogger
from formation_control.nodes.plumbing.messages import ns_to_step


class Command(NamedTuple):
    """A command to publish: v [m/s], omega [rad/s], answering the odometry of ``stamp``
    [ns]; ``data``: its CDR bytes when a compiled path wrote them (None: the node encodes)."""

    v: float
    omega: float
    stamp: int
    data: Optional[bytes] = None


#: What a schedule returns: the commands to publish, in order.
Commands = List[Command]


class Law(Protocol):
    """What a schedule uses of the follower's law (FollowerLaw)."""

    neighbours: Optional[NeighbourPoses]

    def own_pose(self, raw: Pose) -> Pose: ...

    def command(self, leader: Pose, raw: Pose, dt: Optional[float],
                neighbours: Optional[Tuple[Any, int]]) -> Tuple[float, float]: ...

    def restart_estimator(self) -> None: ...


class LockstepSchedule:
    """A step is computed once all its inputs are here, in step order (sample time
    ``tau_ns`` [ns]); ``info`` takes the line of a controller joining a run under way."""

    def __init__(self, law: Law, name: str, tau_ns: int, info: Callable[[str], None]) -> None:
        self.law = law
        self.name = name
        self.tau_ns = tau_ns
        self.info = info
        self.inbox = LockstepInbox(law.neighbours)
        self.leader: Optional[Pose] = None         # realtime's notion: not used here
        #: the command of a step (stamp [ns], leader pose, own pose) by the compiled call,
        #: once it is loaded (no collision avoidance); None: the law's Python
        self.encoded: Optional[Callable[[int, Pose, Pose], Command]] = None

    def take_leader(self, stamp: int, checked: CheckedPose) -> Commands:
        return self._offer(stamp, self.inbox.offer_leader, checked.pose)

    def take_own(self, stamp: int, checked: CheckedPose) -> Commands:
        return self._offer(stamp, self.inbox.offer_own, checked.pose)

    def pose_unknown(self, stamp: int) -> Commands:
        """pose_source tf, no chain at ``stamp``: the step waits for a pose it can place."""
        return []

    def take_neighbour(self, name: str, stamp: int, pose: Pose) -> Commands:
        k = ns_to_step(stamp, self.tau_ns)
        self._join_at(k)
        self.inbox.offer_neighbour(name, k, pose)
        return self._compute([])

    def _offer(self, stamp: int, offer: Callable[[int, Pose], Optional[Any]],
               pose: Pose) -> Commands:
        k = ns_to_step(stamp, self.tau_ns)
        self._join_at(k)
        again = offer(k, pose)            # a repeated tick: the command of that step again
        return self._compute([] if again is None else [again])

    def _join_at(self, k: int) -> None:
        """A controller (re)started while the run is at step k > 0 joins there."""
        if self.inbox.join_at(k):
            self.info(f'{self.name}: joining the lockstep run at step {k}')

    def _compute(self, out: Commands) -> Commands:
        """Every step whose inputs are all here, in order, appended to ``out``."""
        law = self.law
        step = self.inbox.ready()
        while step is not None:
            k, leader, raw = step
            encoded = self.encoded
            if encoded is not None and law.neighbours is None:
                command = encoded(k * self.tau_ns, leader, raw)
            else:
                neighbours = None if law.neighbours is None else law.neighbours.at_step(k)
                command = Command(*law.command(leader, raw, None, neighbours), k * self.tau_ns)
            self.inbox.sent(k, command)
            out.append(command)
            step = self.inbox.ready()
        return out


class RealtimeSchedule:
    """One command per odometry message, the leader carried to its stamp (sample time ``tau``
    [s], leader silent for longer than ``leader_timeout`` [s]: zero commands). ``log`` takes
    the episodes (a loss, a jump), ``info`` the line of a leader back."""

    def __init__(self, law: Law, name: str, predictor: LeaderPredictor, tau: float,
                 leader_timeout: float, log: OnceLogger, info: Callable[[str], None]) -> None:
        self.law = law
        self.name = name
        self.predictor = predictor
        self.tau = tau
        self.leader_timeout = leader_timeout
        self.log = log
        self.info = info
        self.last_command_stamp: Optional[int] = None   # (7) over the real interval

    @property
    def leader(self) -> Optional[Pose]:
        """The newest leader pose taken (None before the first)."""
        return self.predictor.pose

    def take_leader(self, stamp: int, checked: CheckedPose) -> Commands:
        if checked.verdict is PoseVerdict.JUMP:
            self._jumped('leader pose', stamp)
        else:
            self.log.clear('jump_leader pose')
        if self.predictor.offer(checked.pose, stamp, time.monotonic_ns()):
            self.law.restart_estimator()                    # estimator (7) restarts
        return []

    def take_own(self, stamp: int, checked: CheckedPose) -> Commands:
        raw = checked.pose
        if checked.verdict is PoseVerdict.JUMP:
            self._jumped('odometry', stamp)
        else:
            self.log.clear('jump_odometry')
        # the steady clock: a wall-clock step does not make the leader look silent
        if self.predictor.stale(time.monotonic_ns()):
            self.law.own_pose(raw)                  # the heading stays continuous
            if self.predictor.pose is not None:
                self.log.start('leader_lost', f'{self.name}: no leader pose for more than '
                               f'{self.leader_timeout} s: commanding zero')
            return [Command(0.0, 0.0, stamp)]
        # the episode ends once the leader has been back for a while (OnceLogger's quiet
        # time): one line per loss, however many odometry messages it lasted
        self.log.clear('leader_lost', f'{self.name}: leader pose again, resuming', self.info)
        leader = self.predictor.at(stamp)
        dt = None
        if self.last_command_stamp is not None:
            # (7) over the interval that really passed, within [tau / 2, 10 tau]
            dt = measured_interval(stamp, self.last_command_stamp, self.tau)
        self.last_command_stamp = stamp
        law = self.law
        neighbours = None if law.neighbours is None else law.neighbours.newest(stamp)
        return [Command(*law.command(leader, raw, dt, neighbours), stamp)]

    def pose_unknown(self, stamp: int) -> Commands:
        """pose_source tf, no chain at ``stamp`` (a localisation gone quiet): the robot does
        not know where it is in the world, so it stops (zero, answering the odometry); the
        estimator (7) restarts when the pose is back."""
        if self.last_command_stamp is not None:
            self.law.restart_estimator()
            self.last_command_stamp = None
        return [Command(0.0, 0.0, stamp)]

    def take_neighbour(self, name: str, stamp: int, pose: Pose) -> Commands:
        assert self.law.neighbours is not None
        self.law.neighbours.offer(name, stamp, pose)
        return []

    def _jumped(self, what: str, stamp: int) -> None:
        """A pose that moved more than the robot can (a restarted robot_sim or leader, a
        relocalisation) restarts the estimator (7); else theta_d_hat would spike by the jump of
        theta_d over tau and break w_max. One log line per episode."""
        self.law.restart_estimator()
        self.log.start(f'jump_{what}', f'{self.name}: {what} jumped at t = '
                       f'{stamp / NS_PER_S:.3f} s (restarted node?): the estimator restarts')
