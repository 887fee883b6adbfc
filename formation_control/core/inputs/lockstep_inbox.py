"""lockstep: the inputs of one follower's step k, joined strictly in step order.

For step k a follower needs the leader pose and its own odometry stamped t_k (and, with
collision avoidance, every neighbour's pose of t_k: :class:`NeighbourPoses`). Only the current
step is kept (memory stays bounded whatever arrives); a controller started while the run is at
step k > 0 joins there; a repeated tick of the step last answered (the lockstep clock's nudge)
is answered with the same message again. rclpy-free: the node wires topics to it.
"""
from __future__ import annotations

from typing import Any, Dict, Optional, Tuple

from formation_control.core.pose import Pose
from formation_control.core.control.neighbours import NeighbourPoses


class LockstepInbox:
    """The current step's leader pose and own pose, and what was last published."""

    def __init__(self, neighbours: Optional[NeighbourPoses] = None) -> None:
        #: the step whose inputs are being gathered
        self.next_step = 0
        #: the other followers' poses (collision avoidance on), else None
        self.neighbours = neighbours
        self._leader: Dict[int, Pose] = {}
        self._own: Dict[int, Pose] = {}
        self._last_sent: Optional[Tuple[int, Any]] = None

    def join_at(self, step: int) -> bool:
        """A message of ``step``: a follower that has answered nothing yet and holds nothing
        joins a run already at a later step (nothing of the earlier steps will come: the clock
        waits for this one). True when it joined."""
        if self._last_sent is None and step > self.next_step and not self._leader \
                and not self._own:
            self.next_step = step
            return True
        return False

    def offer_leader(self, step: int, pose: Pose) -> Optional[Any]:
        """The leader pose of ``step``: kept for the current step (the first one wins). Returns
        the message to publish again when ``step`` is the one last answered (a repeated
        tick), else None."""
        if step == self.next_step:
            self._leader.setdefault(step, pose)
            return None
        return self._again(step)

    def offer_own(self, step: int, pose: Pose) -> Optional[Any]:
        """This robot's pose of ``step`` (as received: its yaw in (-pi, pi]); as
        :meth:`offer_leader`."""
        if step == self.next_step:
            self._own.setdefault(step, pose)
            return None
        return self._again(step)

    def offer_neighbour(self, name: str, step: int, pose: Pose) -> None:
        """Neighbour ``name``'s pose of ``step`` (kept a few steps ahead, see
        :meth:`NeighbourPoses.offer_step`)."""
        if self.neighbours is not None:
            self.neighbours.offer_step(name, step, pose, self.next_step)

    def ready(self) -> Optional[Tuple[int, Pose, Pose]]:
        """(step, leader pose, own pose) of the current step once everything of it is here,
        taken out; None while a part is missing."""
        k = self.next_step
        if k in self._leader and k in self._own and (
                self.neighbours is None or self.neighbours.complete(k)):
            return k, self._leader.pop(k), self._own.pop(k)
        return None

    def sent(self, step: int, message: Any) -> None:
        """``message`` answered ``step``: the next step begins."""
        self._last_sent = (step, message)
        self.next_step = step + 1

    def _again(self, step: int) -> Optional[Any]:
        if self._last_sent is not None and step == self._last_sent[0]:
            return self._last_sent[1]
        return None
