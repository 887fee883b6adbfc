"""The follower's one input check: every pose it receives (the leader's, its own odometry, a
neighbour's) is checked field by field and against the one pose stream of its topic
(:class:`formation_control.core.inputs.received.PoseGate`) before it is used; a refused one is
counted per input and logged once per episode."""
from __future__ import annotations

from typing import Callable, Dict, NamedTuple, Optional

from formation_control.core.inputs.received import (pose_problem, PoseGate, PoseVerdict,
                                                    stamp_problem)
from formation_control.core.pose import Pose, StampedPose
from formation_control.core.inputs.stamps import NS_PER_S, yaw_of
from formation_control.core.inputs.tf_buffer import TransformUnavailable
from formation_control.nodes.plumbing.logs import OnceLogger


def neighbour_key(name: str) -> str:
    """The input key of neighbour ``name`` (no follower name holds a space: no clash with the
    keys 'leader' and 'own')."""
    return f'neighbour {name}'


class CheckedPose(NamedTuple):
    """A received pose that passed the check: in the world frame, and its stream's verdict
    (:attr:`PoseVerdict.TAKE` or :attr:`PoseVerdict.JUMP`)."""

    pose: Pose
    verdict: PoseVerdict


class Input(NamedTuple):
    """One input of the follower: the counter of ``PoseInputs.refused`` its refusals go to,
    what the log lines call it, and how many publishers its topic has now."""

    counter: str
    what: str
    publisher_count: Callable[[], int]


class PoseInputs:
    """The inputs of follower ``name`` of a robot of ``v_max`` [m/s] and ``omega_max``
    [rad/s]: a gate per input key, ``refused`` counts per counter ('leader', 'own',
    'neighbours')."""

    def __init__(self, name: str, v_max: float, omega_max: float, log: OnceLogger,
                 info: Callable[[str], None]) -> None:
        self.name = name
        self.v_max, self.omega_max = v_max, omega_max
        self.log = log
        self.info = info
        self.gates: Dict[str, PoseGate] = {}
        self.inputs: Dict[str, Input] = {}
        self.refused = {'leader': 0, 'own': 0, 'neighbours': 0}
        #: the last refusal was of a good pose with no transform into the world frame
        self.unplaced = False
        #: what the follower does while its own pose cannot be placed (said in the log line)
        self.unplaced_own = 'not used until the chain is whole again'

    def add(self, key: str, counter: str, what: str, publisher_count: Callable[[], int]) -> None:
        """An input ``key`` (its refusals counted in ``refused[counter]``, called ``what`` in
        the log) whose topic has ``publisher_count()`` publishers."""
        self.gates[key] = PoseGate(self.v_max, self.omega_max)
        self.inputs[key] = Input(counter, what, publisher_count)

    def checked(self, key: str, received: StampedPose,
                to_world: Callable[[float, float, float], Pose]) -> Optional[CheckedPose]:
        """A pose received on input ``key`` in the world frame (``to_world`` maps it there) and
        its stream's verdict, or None when it is refused and counted: a bad field, another
        publisher's (see PoseGate), or ``to_world`` raised TransformUnavailable (then
        ``unplaced`` is True). Never raises."""
        stamp, x, y, qx, qy, qz, qw = received
        what = self.inputs[key].what
        problem = stamp_problem(stamp) or pose_problem(x, y, qx, qy, qz, qw)
        self.unplaced = False
        if problem is None:
            try:
                pose = to_world(float(x), float(y), yaw_of(qx, qy, qz, qw))
            except TransformUnavailable as exc:     # pose_source tf: no chain at the stamp
                self.unplaced = True
                self._refuse(key, received, f'not placed in the world frame: {exc}',
                             self.unplaced_own if key == 'own'
                             else 'not used until the chain is whole again')
                return None
            verdict = self.gates[key].offer(pose, stamp, self.inputs[key].publisher_count)
            if verdict.taken:
                self.log.clear(f'bad_{key}', f'{self.name}: {what} usable again', self.info)
                return CheckedPose(pose, verdict)
            problem = ('not newer than the last one, while several nodes publish it'
                       if verdict is PoseVerdict.STALE else 'out of reach of the last one, '
                       'while several nodes publish it: another publisher\'s')
        self._refuse(key, received, problem, 'keeping the last good one')
        return None

    def _refuse(self, key: str, received: StampedPose, problem: str, then: str) -> None:
        """Count a refused pose of input ``key`` and log it once per episode."""
        stamp, x, y, qx, qy, qz, qw = received
        self.refused[self.inputs[key].counter] += 1
        self.log.start(f'bad_{key}', f'{self.name}: refused {self.inputs[key].what} ({x}, {y}, '
                       f'q = [{qx}, {qy}, {qz}, {qw}], stamp {stamp / NS_PER_S:.9f} s): '
                       f'{problem}; {then}')
