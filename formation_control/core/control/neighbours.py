"""The other followers' poses one follower filters its command against (collision avoidance).

rclpy-free: the follower node feeds it the neighbours' odometry and asks for the rows of
:func:`formation_control.core.control.safety.safety_filter`. Two ways of asking, one per time mode:

* lockstep: the poses stamped t_k of every neighbour (:meth:`NeighbourPoses.at_step`), once
  all are here; the step is not computed before, as in the offline simulator;
* realtime: each neighbour's newest pose, with the distance it may have moved since as the
  margin of the row (:meth:`NeighbourPoses.newest`); a pose older than ``timeout`` is left out.
"""
from __future__ import annotations

from typing import Dict, Sequence, Tuple

import numpy as np
from numpy.typing import NDArray

from formation_control.core.pose import Pose
from formation_control.core.inputs.stamps import NS_PER_S

#: Steps ahead of the current one a lockstep follower keeps neighbour poses for.
MAX_STEPS_AHEAD = 64


class NeighbourPoses:
    """Poses of the followers ``names`` (x [m], y [m], theta [rad]).

    ``speed`` [m/s] is the fastest a look-ahead point moves, sqrt(v_max^2 + (l omega_max)^2):
    realtime rows take off ``speed`` x age of the pose from the gap. ``timeout`` [s]: older
    realtime poses are left out (the robot is gone).
    """

    def __init__(self, names: Sequence[str], speed: float, timeout: float) -> None:
        self.names = tuple(names)
        self.speed = float(speed)
        self.timeout_ns = int(timeout * NS_PER_S)
        self._newest: Dict[str, Tuple[int, Pose]] = {}
        self._steps: Dict[int, Dict[str, Pose]] = {}
        self._rows = np.zeros((max(len(self.names), 1), 4))

    # --- realtime ----------------------------------------------------------------------------
    def offer(self, name: str, stamp: int, pose: Pose) -> None:
        """A pose of ``name`` stamped ``stamp`` [ns]; kept when it is the newest."""
        held = self._newest.get(name)
        if held is None or stamp >= held[0]:
            self._newest[name] = (stamp, pose)

    def newest(self, stamp: int) -> Tuple[NDArray[np.float64], int]:
        """Rows for a command at ``stamp`` [ns]: each neighbour's newest pose not older than
        the timeout, its margin the distance it may have moved since [m]."""
        count = 0
        for name in self.names:
            held = self._newest.get(name)
            if held is None or stamp - held[0] > self.timeout_ns:
                continue
            age = max(stamp - held[0], 0) / NS_PER_S
            self._fill(count, held[1], self.speed * age)
            count += 1
        return self._rows, count

    # --- lockstep ----------------------------------------------------------------------------
    def offer_step(self, name: str, step: int, pose: Pose, current: int) -> None:
        """The pose of ``name`` at step ``step``; kept for ``current`` <= step <
        ``current`` + :data:`MAX_STEPS_AHEAD` (the first one of a repeated step wins)."""
        if current <= step < current + MAX_STEPS_AHEAD and name in self.names:
            self._steps.setdefault(step, {}).setdefault(name, pose)

    def complete(self, step: int) -> bool:
        """Every neighbour's pose of ``step`` is here."""
        return len(self._steps.get(step, ())) == len(self.names)

    def at_step(self, step: int) -> Tuple[NDArray[np.float64], int]:
        """Rows of step ``step`` (margins 0), in the order of ``names``; forgets it and every
        earlier step."""
        poses = self._steps.pop(step, {})
        for k in [k for k in self._steps if k < step]:
            del self._steps[k]
        count = 0
        for name in self.names:
            pose = poses.get(name)
            if pose is not None:
                self._fill(count, pose, 0.0)
                count += 1
        return self._rows, count

    def waiting_for(self, step: int) -> Tuple[str, ...]:
        """The neighbours whose pose of ``step`` has not come."""
        have = self._steps.get(step, {})
        return tuple(name for name in self.names if name not in have)

    def _fill(self, row: int, pose: Pose, margin: float) -> None:
        self._rows[row, 0] = pose[0]
        self._rows[row, 1] = pose[1]
        self._rows[row, 2] = pose[2]
        self._rows[row, 3] = margin
