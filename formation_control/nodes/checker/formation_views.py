"""What the checker publishes for a viewer (RViz, Foxglove): ``/formation/markers`` (slots,
polygon, leader, bodies, violations) every ``markers_every`` leader states, and per follower
``/<robot>/formation_error`` (geometry_msgs/Vector3Stamped: e_x, e_y [m] in the world frame,
D [m] of (36) in ``vector.z``) every ``errors_every`` states of the robot. In lockstep a
robot's error at t_k is against the leader pose of t_k (a state waits for it), so the topic is
the same on every run; in realtime against the newest leader pose. In lockstep the markers of
t_k wait too: for every robot's state of t_k and every robot's commands before t_k (the
violations they draw), so two runs of one config record the same markers."""
from __future__ import annotations

import math
from typing import Callable, Dict, List, Optional, Tuple

from geometry_msgs.msg import Vector3Stamped
from rclpy.node import Node
from visualization_msgs.msg import MarkerArray

from formation_control.core.control.slots import slot_goal
from formation_control.core.config.scenario import Scenario
from formation_control.core.reference.settle import RearmedPromise
from formation_control.nodes.checker.robot_watch import MAX_VIOLATION_MARKERS, RobotWatch
from formation_control.core.topics import WORLD_FRAME
from formation_control.nodes.plumbing.cdr_arrays import MarkerArrayWriter
from formation_control.nodes.plumbing.cdr_writers import Vector3StampedWriter
from formation_control.nodes.plumbing.visuals import marker_specs
from formation_control.core.topics import MARKERS_TOPIC

#: Leader poses kept by stamp (the formation error of a state is against the leader pose of the
#: same stamp).
LEADER_POSES_KEPT = 256


class FormationViews:
    """The markers and formation errors of ``scenario``'s formation, from ``robots``."""

    def __init__(self, node: Node, scenario: Scenario, robots: Dict[str, RobotWatch],
                 markers_every: int, errors_every: int, lockstep: bool,
                 world: str = WORLD_FRAME,
                 promises: Optional[Dict[str, RearmedPromise]] = None,
                 t0: Callable[[], float] = lambda: 0.0, step_ns: int = 10_000_000) -> None:
        self.scenario = scenario
        self.node = node
        #: each follower's re-armed promise, offered every state's D and cos e_theta
        self.promises = promises or {}
        self.t0 = t0
        self.step_ns = step_ns                        # tau [ns]
        #: lockstep: each follower's pose by stamp, and the leader stamps whose markers wait
        self.poses_at: Dict[int, Dict[str, Tuple[float, float, float]]] = {}
        self.pending: List[int] = []
        self.first_leader_stamp = -1
        self.world = world                          # the frame the views are drawn in
        self.lockstep = lockstep
        #: lockstep: follower states waiting for the leader pose of their stamp
        self.waiting: Dict[int, List[Tuple[RobotWatch, Tuple[float, float, float]]]] = {}
        self.last_stamp: Dict[str, int] = {}          # robot -> its newest state's stamp
        self.robots = robots
        self.markers_every, self.errors_every = markers_every, errors_every
        formation = scenario.formation
        self.slots = {} if formation is None else dict(zip(formation.followers, formation.slots))
        self.leader_poses: Dict[int, Tuple[float, float, float]] = {}   # stamp -> pose
        self.leader_states = 0
        self.markers_pub = node.create_publisher(MarkerArray, MARKERS_TOPIC, 10)
        self.marker_writer = MarkerArrayWriter()
        self.error_writer = Vector3StampedWriter(world)
        self.error_pubs = {name: node.create_publisher(Vector3Stamped,
                                                       f'/{name}/formation_error', 10)
                           for name in self.slots}

    def leader_state(self, stamp: int, pose: Tuple[float, float, float]) -> None:
        """A leader state: kept for the followers' errors; every ``markers_every``-th one the
        formation's markers at that instant (slots from the leader pose, every robot's body,
        every violation so far). A stamp seen before (a repeated lockstep tick) is not counted
        again."""
        if stamp in self.leader_poses:
            return
        self.leader_poses[stamp] = pose
        if self.first_leader_stamp < 0:
            self.first_leader_stamp = stamp
        while len(self.leader_poses) > LEADER_POSES_KEPT:
            del self.leader_poses[next(iter(self.leader_poses))]
        for watch, robot_pose in self.waiting.pop(stamp, ()):
            self._error(watch, stamp, robot_pose)
        self.leader_states += 1
        if not self.markers_every or (self.leader_states - 1) % self.markers_every:
            return
        if self.lockstep:
            self.pending.append(stamp)
            self.commands_in()
            return
        robots = [(w.name, (w.position[0], w.position[1], w.yaw))
                  for w in self.robots.values() if w.name != 'leader']
        violations = [(w.name, e.x, e.y, e.peak)
                      for w in self.robots.values() for e in w.violations
                      if math.isfinite(e.x)][-MAX_VIOLATION_MARKERS:]
        self._draw(stamp, pose, robots, violations)

    def commands_in(self) -> None:
        """lockstep: draw the markers that wait, in stamp order, once every follower's state
        of their stamp and every robot's commands before it are here."""
        while self.pending:
            stamp = self.pending[0]
            poses = self.poses_at.get(stamp, {})
            first = stamp == self.first_leader_stamp
            if len(poses) < len(self.slots) or not (first or all(
                    w.last_stamp >= stamp - self.step_ns for w in self.robots.values())):
                if len(self.pending) <= LEADER_POSES_KEPT:
                    return
            else:
                robots = [(name, poses[name]) for name in self.slots]
                violations = [(w.name, x, y, peak) for w in self.robots.values()
                              for x, y, peak in w.violation_marks(stamp, self.step_ns)
                              if math.isfinite(x)][-MAX_VIOLATION_MARKERS:]
                leader = self.leader_poses.get(stamp)
                if leader is not None:
                    self._draw(stamp, leader, robots, violations)
            self.pending.pop(0)        # drawn, or given up (a robot fell silent)
            for old in [s for s in self.poses_at if s <= stamp]:
                del self.poses_at[old]

    def _draw(self, stamp: int, pose: Tuple[float, float, float],
              robots: List[Tuple[str, Tuple[float, float, float]]],
              violations: List[Tuple[str, float, float, float]]) -> None:
        lx, ly, lyaw = pose
        slots = [slot_goal(lx, ly, lyaw, slot.radius, slot.angle)
                 for slot in self.slots.values()]
        barrier = self.scenario.barrier
        body = barrier.separation if barrier.enabled else self.scenario.robot.wheel_base
        self.markers_pub.publish(self.marker_writer.encode(
            stamp, self.world, marker_specs(pose, slots, robots, body, violations)))

    def follower_state(self, watch: RobotWatch, stamp: int) -> None:
        """/<robot>/formation_error at the robot's state ``stamp``, against the leader pose of
        the same stamp (lockstep: the state waits for it; realtime: the newest one when that
        one is not here). A stamp seen before is not counted again."""
        if watch.name not in self.error_pubs or self.last_stamp.get(watch.name) == stamp:
            return
        self.last_stamp[watch.name] = stamp
        robot_pose = (watch.position[0], watch.position[1], watch.yaw)
        if self.lockstep:
            self.poses_at.setdefault(stamp, {})[watch.name] = robot_pose
            while len(self.poses_at) > LEADER_POSES_KEPT:
                del self.poses_at[next(iter(self.poses_at))]
            self.commands_in()
        if self.lockstep and stamp not in self.leader_poses:
            self.waiting.setdefault(stamp, []).append((watch, robot_pose))
            while len(self.waiting) > LEADER_POSES_KEPT:
                del self.waiting[next(iter(self.waiting))]
            return
        self._error(watch, stamp, robot_pose)

    def _error(self, watch: RobotWatch, stamp: int,
               robot_pose: Tuple[float, float, float]) -> None:
        if not self.leader_poses:
            return
        watch.states += 1
        lx, ly, lyaw = self.leader_poses.get(stamp) or next(reversed(self.leader_poses.values()))
        slot = self.slots[watch.name]
        gx, gy = slot_goal(lx, ly, lyaw, slot.radius, slot.angle)
        x, y, yaw = robot_pose
        ex, ey = gx - x, gy - y
        distance = math.hypot(ex, ey)
        promise = self.promises.get(watch.name)
        if promise is not None:
            offer_state(self.node, watch.name, promise, stamp / 1e9 - self.t0(), distance,
                        ex, ey, yaw)
        if not self.errors_every or (watch.states - 1) % self.errors_every:
            return
        # as CDR bytes: a message object cost 15 us each, 500 a second with 50 robots
        self.error_pubs[watch.name].publish(self.error_writer.encode(stamp, ex, ey, distance))


def offer_state(node: Node, name: str, promise: RearmedPromise, t: float, distance: float,
                ex: float, ey: float, yaw: float) -> None:
    """One state of robot ``name`` for its re-armed promise (cos e_theta from the error
    (ex, ey) [m] and the heading ``yaw`` [rad]; 1 on the goal); a WARN line when it breaks."""
    cos_e = (ex * math.cos(yaw) + ey * math.sin(yaw)) / distance if distance > 1e-6 else 1.0
    if promise.offer(t, distance, cos_e):
        node.get_logger().warning(
            f'{name}: D = {distance:.4f} m above b_D = {promise.bound_D:.4g} m at t = {t:.2f} '
            f's, after its re-armed settle time T_D_rearmed = {promise.armed_at:.2f} s: the '
            'promise is broken')
