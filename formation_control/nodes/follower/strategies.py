"""The follower's two time modes, each a strategy the controller node chooses once at start-up:
what a leader pose, an own odometry message and a neighbour's odometry do.

- :class:`LockstepMode`: a step's command is computed once the leader pose, the own odometry
  (and with collision avoidance every neighbour's) stamped t_k are here, steps strictly in
  order (:class:`formation_control.core.inputs.lockstep_inbox.LockstepInbox`).
- :class:`RealtimeMode`: one command per odometry message, with the leader carried to its stamp
  (:class:`formation_control.core.control.leader_predictor.LeaderPredictor`); a silent leader
  makes the command zero, a leader or odometry that jumps restarts the estimator (7).
"""
from __future__ import annotations

import time
from typing import Any, Callable, Optional, Protocol, Tuple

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


class Follower(Protocol):
    """What a time mode uses of the follower node."""

    name: str
    log: OnceLogger
    neighbours: Optional[NeighbourPoses]

    def info(self, line: str) -> None: ...

    def own_pose(self, raw: Pose) -> Pose: ...

    def command(self, leader: Pose, own: Pose,
                dt: Optional[float] = None) -> Tuple[float, float]: ...

    def filtered(self, v: float, omega: float, own: Pose, rows: Any,
                 count: int) -> Tuple[float, float]: ...

    def send(self, v: float, omega: float, stamp: int) -> Any: ...

    def resend(self, published: Any) -> None: ...

    def restart_estimator(self) -> None: ...


class LockstepMode:
    """A step is computed once all its inputs are here, in step order (sample time
    ``tau_ns`` [ns])."""

    def __init__(self, follower: Follower, tau_ns: int) -> None:
        self.follower = follower
        self.tau_ns = tau_ns
        self.inbox = LockstepInbox(follower.neighbours)
        self.leader: Optional[Pose] = None         # realtime's notion: not used here

    def take_leader(self, stamp: int, checked: CheckedPose) -> None:
        self._offer(stamp, self.inbox.offer_leader, checked.pose)

    def take_own(self, stamp: int, checked: CheckedPose) -> None:
        self._offer(stamp, self.inbox.offer_own, checked.pose)

    def pose_unknown(self, stamp: int) -> None:
        """pose_source tf, no chain at ``stamp``: the step waits for a pose it can place."""

    def take_neighbour(self, name: str, stamp: int, pose: Pose) -> None:
        k = ns_to_step(stamp, self.tau_ns)
        self._join_at(k)
        self.inbox.offer_neighbour(name, k, pose)
        self._compute()

    def _offer(self, stamp: int, offer: Callable[[int, Pose], Any], pose: Pose) -> None:
        k = ns_to_step(stamp, self.tau_ns)
        self._join_at(k)
        again = offer(k, pose)
        if again is not None:
            self.follower.resend(again)                 # a repeated tick: resend
        self._compute()

    def _join_at(self, k: int) -> None:
        """A controller (re)started while the run is at step k > 0 joins there."""
        if self.inbox.join_at(k):
            self.follower.info(f'{self.follower.name}: joining the lockstep run at step {k}')

    def _compute(self) -> None:
        f = self.follower
        step = self.inbox.ready()
        while step is not None:
            k, leader, raw = step
            v, omega = f.command(leader, f.own_pose(raw))
            if f.neighbours is not None:
                v, omega = f.filtered(v, omega, raw, *f.neighbours.at_step(k))
            self.inbox.sent(k, f.send(v, omega, k * self.tau_ns))
            step = self.inbox.ready()


class RealtimeMode:
    """One command per odometry message, the leader carried to its stamp (sample time ``tau``
    [s], leader silent for longer than ``leader_timeout`` [s]: zero commands)."""

    def __init__(self, follower: Follower, predictor: LeaderPredictor, tau: float,
                 leader_timeout: float) -> None:
        self.follower = follower
        self.predictor = predictor
        self.tau = tau
        self.leader_timeout = leader_timeout
        self.last_command_stamp: Optional[int] = None   # (7) over the real interval

    @property
    def leader(self) -> Optional[Pose]:
        """The newest leader pose taken (None before the first)."""
        return self.predictor.pose

    def take_leader(self, stamp: int, checked: CheckedPose) -> None:
        f = self.follower
        pose = checked.pose
        if checked.verdict is PoseVerdict.JUMP:
            self._jumped('leader pose', stamp)
        else:
            f.log.clear('jump_leader pose')
        if self.predictor.offer(pose, stamp, time.monotonic_ns()):
            f.restart_estimator()                    # estimator (7) restarts

    def take_own(self, stamp: int, checked: CheckedPose) -> None:
        f = self.follower
        raw = checked.pose
        own = f.own_pose(raw)
        if checked.verdict is PoseVerdict.JUMP:
            self._jumped('odometry', stamp)
        else:
            f.log.clear('jump_odometry')
        # the steady clock: a wall-clock step does not make the leader look silent
        if self.predictor.stale(time.monotonic_ns()):
            if self.predictor.pose is not None:
                f.log.start('leader_lost', f'{f.name}: no leader pose for more than '
                            f'{self.leader_timeout} s: commanding zero')
            f.send(0.0, 0.0, stamp)
            return
        # the episode ends once the leader has been back for a while (OnceLogger's quiet
        # time): one line per loss, however many odometry messages it lasted
        f.log.clear('leader_lost', f'{f.name}: leader pose again, resuming', f.info)
        leader = self.predictor.at(stamp)
        dt = None
        if self.last_command_stamp is not None:
            # (7) over the interval that really passed, within [tau / 2, 10 tau]
            dt = measured_interval(stamp, self.last_command_stamp, self.tau)
        self.last_command_stamp = stamp
        v, omega = f.command(leader, own, dt)
        if f.neighbours is not None:
            v, omega = f.filtered(v, omega, raw, *f.neighbours.newest(stamp))
        f.send(v, omega, stamp)

    def pose_unknown(self, stamp: int) -> None:
        """pose_source tf, no chain at ``stamp`` (a localisation gone quiet): the robot does
        not know where it is in the world, so it stops (zero, answering the odometry); the
        estimator (7) restarts when the pose is back."""
        if self.last_command_stamp is not None:
            self.follower.restart_estimator()
            self.last_command_stamp = None
        self.follower.send(0.0, 0.0, stamp)

    def take_neighbour(self, name: str, stamp: int, pose: Pose) -> None:
        assert self.follower.neighbours is not None
        self.follower.neighbours.offer(name, stamp, pose)

    def _jumped(self, what: str, stamp: int) -> None:
        """A pose that moved more than the robot can (a restarted robot_sim or leader, a
        relocalisation) restarts the estimator (7); else theta_d_hat would spike by the jump of
        theta_d over tau and break w_max. One log line per episode."""
        f = self.follower
        f.restart_estimator()
        f.log.start(f'jump_{what}', f'{f.name}: {what} jumped at t = {stamp / NS_PER_S:.3f} s '
                    '(restarted node?): the estimator restarts')
