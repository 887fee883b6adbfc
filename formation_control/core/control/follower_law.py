"""The command of one follower from its inputs, as both time modes compute it: the own heading
made continuous, the controller (40), (41) towards the slot goal (36) of the leader, and with
collision avoidance the barrier filter (:mod:`formation_control.core.control.safety`) against
the neighbours' poses. One object per follower, its state the heading and the estimator (7)
memory; rclpy-free (``nodes.follower`` wires topics to it)."""
from __future__ import annotations

from typing import Any, Optional, Tuple

from formation_control.core.config.scenario import RobotParams, SafetyParams, Slot
from formation_control.core.control.controller import TrackingController, unwrap_against
from formation_control.core.control.neighbours import NeighbourPoses
from formation_control.core.control.safety import compiled_safety_filter, FilterFunction
from formation_control.core.control.slots import slot_goal
from formation_control.core.pose import Pose


class FollowerLaw:
    """(40), (41) on ``slot`` with ``controller``; with ``neighbours`` (collision avoidance on)
    every command goes through the filter of ``barrier`` for ``robot``."""

    def __init__(self, controller: TrackingController, slot: Slot, robot: RobotParams,
                 barrier: SafetyParams, neighbours: Optional[NeighbourPoses]) -> None:
        self.controller = controller
        self.slot = slot
        self.robot = robot
        self.barrier = barrier
        self.neighbours = neighbours
        #: the continuous heading made from the odometry yaws [rad] (None before the first)
        self.heading: Optional[float] = None
        #: how often the estimator (7) restarted (a leader back from silence, a pose jump)
        self.estimator_restarts = 0
        self.safety_filter: Optional[FilterFunction] = None
        if neighbours is not None:
            # compiled (or loaded from numba's cache) before the node subscribes to anything:
            # a lockstep clock must not tick while a follower still compiles
            self.safety_filter = compiled_safety_filter()
            self.filtered(0.0, 0.0, (0.0, 0.0, 0.0), *neighbours.newest(0))

    def own_pose(self, raw: Pose) -> Pose:
        """The own pose with a continuous heading: the controller compares it with the
        unwrapped theta_d."""
        yaw = raw[2]
        self.heading = yaw if self.heading is None else unwrap_against(yaw, self.heading)
        return raw[0], raw[1], self.heading

    def restart_estimator(self) -> None:
        """Forget theta_d: the next step restarts (7) with theta_d_hat = 0."""
        self.controller.reset()
        self.estimator_restarts += 1

    def command(self, leader: Pose, raw: Pose, dt: Optional[float],
                neighbours: Optional[Tuple[Any, int]]) -> Tuple[float, float]:
        """The command (v [m/s], omega [rad/s]) for the own pose ``raw`` (yaw as received)
        and ``leader``: (40), (41) towards the slot goal (36) over ``dt`` [s] (None: tau), then
        with ``neighbours`` (their rows and count) the collision-avoidance filter."""
        own = self.own_pose(raw)
        gx, gy = slot_goal(leader[0], leader[1], leader[2], self.slot.radius, self.slot.angle)
        cmd = self.controller.command(gx, gy, own[0], own[1], own[2], dt)
        if neighbours is None:
            return cmd.v, cmd.omega
        return self.filtered(cmd.v, cmd.omega, raw, *neighbours)

    def filtered(self, v: float, omega: float, own: Pose, rows: Any,
                 count: int) -> Tuple[float, float]:
        """The command (v [m/s], omega [rad/s]) through the collision-avoidance filter; ``own``
        with the yaw as received (the offline simulator feeds the filter the same)."""
        assert self.safety_filter is not None            # collision avoidance on
        b, robot = self.barrier, self.robot
        v, omega, _, _ = self.safety_filter(
            float(v), float(omega), float(own[0]), float(own[1]), float(own[2]), rows, count,
            b.robot_radius, b.lookahead, b.gamma, b.sensing_range, robot.v_max,
            robot.omega_max, self.controller.tau)
        return float(v), float(omega)
