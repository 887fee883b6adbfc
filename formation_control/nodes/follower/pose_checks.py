"""The follower's one input check: every pose it receives (the leader's, its own odometry, a
neighbour's) is checked field by field and against the one pose stream of its topic
(:class:`formation_control.core.inputs.received.PoseGate`) before it is used; a refused one is
counted per input and logged once per episode."""
from __future__ import annotations

from typing import Callable, Dict, Optional, Tuple

from formation_control.core.pose import Pose
from formation_control.core.inputs.received import pose_problem, PoseGate, stamp_problem
from formation_control.core.inputs.stamps import NS_PER_S, yaw_of
from formation_control.nodes.plumbing.logs import OnceLogger


def neighbour_key(name: str) -> str:
    """The input key of neighbour ``name`` (no follower name holds a space: no clash with the
    keys 'leader' and 'own')."""
    return f'neighbour {name}'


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
        self.publisher_counts: Dict[str, Callable[[], int]] = {}   # publishers per topic, now
        self.refused = {'leader': 0, 'own': 0, 'neighbours': 0}

    def add(self, key: str, publisher_count: Callable[[], int]) -> None:
        """An input ``key`` whose topic has ``publisher_count()`` publishers."""
        self.gates[key] = PoseGate(self.v_max, self.omega_max)
        self.publisher_counts[key] = publisher_count

    def checked(self, key: str, counter: str, what: str, stamp: int, x: float, y: float,
                qx: float, qy: float, qz: float, qw: float,
                to_world: Callable[[float, float, float], Pose]) -> Optional[Tuple[Pose, str]]:
        """A received pose in the world frame (``to_world`` maps it there) and its gate's
        verdict ('take' or 'jump'), or None when it is refused, counted in
        ``refused[counter]``: a bad field, or another publisher's (see PoseGate). Never
        raises."""
        problem = stamp_problem(stamp) or pose_problem(x, y, qx, qy, qz, qw)
        if problem is None:
            pose = to_world(float(x), float(y), yaw_of(qx, qy, qz, qw))
            verdict = self.gates[key].offer(pose, stamp, self.publisher_counts[key])
            if verdict in ('take', 'jump'):
                self.log.clear(f'bad_{key}', f'{self.name}: {what} usable again', self.info)
                return pose, verdict
            problem = ('not newer than the last one, while several nodes publish it'
                       if verdict == 'stale' else 'out of reach of the last one, while several '
                       'nodes publish it: another publisher\'s')
        self.refused[counter] += 1
        self.log.start(f'bad_{key}', f'{self.name}: refused {what} ({x}, {y}, q = [{qx}, '
                       f'{qy}, {qz}, {qw}], stamp {stamp / NS_PER_S:.9f} s): {problem}; '
                       'keeping the last good one')
        return None
