"""Goals sent to the virtual leader while it runs (``trajectory.type: goals``):
``/formation/goal_pose`` (geometry_msgs/PoseStamped, RViz's "2D Goal Pose", Foxglove's publish
panel: the remaining goals become this one) and ``/formation/goal_path`` (nav_msgs/Path: they
become its poses).

A goal is checked on arrival: in the world frame (an empty frame_id is taken as it), finite,
within ``goal_range`` of the leader; a refused one gives one line and a ``/diagnostics`` WARN
(``virtual_leader: goals``) and the plan in force stays. An accepted one waits for the leader's
next step boundary (lockstep: the first one at or after its stamp, when the stamp is a time of
this run), where the leader replans from the reference's state then
(formation_control.core.reference.goals) and checks the new plan as check_formation would."""
from __future__ import annotations

import math
from typing import Callable, List, NamedTuple, Optional, Tuple, Union

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from rclpy.node import Node

from formation_control.core.inputs.stamps import to_ns
from formation_control.core.inputs.tf_buffer import frame_name
from formation_control.core.topics import GOAL_PATH_TOPIC, GOAL_POSE_TOPIC
from formation_control.nodes.plumbing.qos import GOAL_QOS
from formation_control.core.topics import DIAGNOSTICS_TOPIC

#: A lockstep goal stamped further ahead than this many steps is not a time of this run (a
#: wall-clock stamp): it is taken at the next step boundary.
MAX_WAIT_STEPS = 10_000_000
#: Most poses of one goal path.
MAX_GOALS = 10_000


def _stamp(msg: Union[PoseStamped, Path]) -> int:
    """The header stamp of a goal message [ns]."""
    return to_ns(msg.header.stamp.sec, msg.header.stamp.nanosec)


class PendingGoals(NamedTuple):
    """Goals [m] accepted, waiting for step ``due`` (None: the next boundary); where from."""

    goals: List[Tuple[float, float]]
    due: Optional[int]
    source: str


class LiveGoals:
    """The live goals of the leader ``node`` in frame ``world``: ``where()`` gives the leader's
    position [m], ``goal_range`` [m]; ``stepped`` (lockstep): a goal waits for its stamp's step
    of ``tau_ns`` [ns]."""

    def __init__(self, node: Node, world: str, goal_range: float,
                 where: Callable[[], Tuple[float, float]], stepped: bool, tau_ns: int) -> None:
        self.node = node
        self.world = frame_name(world)
        self.goal_range = goal_range
        self.where = where
        self.stepped, self.tau_ns = stepped, tau_ns
        self.pending: Optional[PendingGoals] = None
        self.refused = 0
        self.accepted = 0
        self.diagnostics = node.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 10)
        node.create_subscription(PoseStamped, GOAL_POSE_TOPIC, self._on_pose, GOAL_QOS)
        node.create_subscription(Path, GOAL_PATH_TOPIC, self._on_path, GOAL_QOS)

    def _on_pose(self, msg: PoseStamped) -> None:
        p = msg.pose.position
        self._offer(_stamp(msg), [(p.x, p.y)], [msg.header.frame_id], GOAL_POSE_TOPIC)

    def _on_path(self, msg: Path) -> None:
        if not msg.poses:
            self.refuse(f'{GOAL_PATH_TOPIC}: a path without a pose')
            return
        if len(msg.poses) > MAX_GOALS:
            self.refuse(f'{GOAL_PATH_TOPIC}: {len(msg.poses)} poses, at most {MAX_GOALS}')
            return
        frames = [p.header.frame_id or msg.header.frame_id for p in msg.poses]
        self._offer(_stamp(msg), [(p.pose.position.x, p.pose.position.y) for p in msg.poses],
                    [msg.header.frame_id] + frames, GOAL_PATH_TOPIC)

    def _offer(self, stamp: int, goals: List[Tuple[float, float]], frames: List[str],
               source: str) -> None:
        """Goals [m] stamped ``stamp`` [ns] in ``frames``, from topic ``source``."""
        wrong = next((f for f in frames if f and frame_name(f) != self.world), None)
        if wrong is not None:
            self.refuse(f'{source}: a goal in frame {wrong!r}, not the world frame '
                        f'{self.world!r} (world_frame)')
            return
        bad = next(((x, y) for x, y in goals if not (math.isfinite(x) and math.isfinite(y))),
                   None)
        if bad is not None:
            self.refuse(f'{source}: a goal that is not a number: ({bad[0]}, {bad[1]})')
            return
        lx, ly = self.where()
        far = next(((x, y) for x, y in goals if math.hypot(x - lx, y - ly) > self.goal_range),
                   None)
        if far is not None:
            self.refuse(f'{source}: goal ({far[0]:.3f}, {far[1]:.3f}) is '
                        f'{math.hypot(far[0] - lx, far[1] - ly):.1f} m from the leader, beyond '
                        f'goal_range = {self.goal_range:g} m')
            return
        due = None
        if self.stepped and stamp > 0:
            due = -(-stamp // self.tau_ns)              # the first step at or after the stamp
        self.pending = PendingGoals([(float(x), float(y)) for x, y in goals], due, source)

    def take(self, step: int) -> Optional[PendingGoals]:
        """The goals due at ``step`` (and forget them), else None."""
        pending = self.pending
        if pending is None or (pending.due is not None
                               and 0 < pending.due - step < MAX_WAIT_STEPS):
            return None
        self.pending = None
        return pending

    def refuse(self, line: str) -> None:
        """One line and a WARN: the plan in force stays."""
        self.refused += 1
        self.node.get_logger().warning(f'refused {line}; the plan in force stays')
        self._status(DiagnosticStatus.WARN, f'refused: {line}')

    def accepted_plan(self, line: str) -> None:
        """A new plan in force: its line and an OK status."""
        self.accepted += 1
        self.node.get_logger().info(line)
        self._status(DiagnosticStatus.OK, line)

    def _status(self, level: bytes, message: str) -> None:
        status = DiagnosticStatus()
        status.name = 'virtual_leader: goals'
        status.hardware_id = 'formation'
        status.level = level
        status.message = message
        status.values = [KeyValue(key='accepted', value=str(self.accepted)),
                         KeyValue(key='refused', value=str(self.refused))]
        array = DiagnosticArray()
        array.header.stamp = self.node.get_clock().now().to_msg()
        array.status = [status]
        self.diagnostics.publish(array)
