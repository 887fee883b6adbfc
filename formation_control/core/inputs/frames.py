"""Planar frames: a pose given in a robot's own odom frame, seen in the formation's world frame.

A robot that the formation did not start (a TurtleBot3, a ros2_control diff_drive_controller)
publishes odometry in its own ``odom`` frame, which starts where the robot was switched on.
``odom_origin`` = (x [m], y [m], yaw [rad]) is the pose of that frame in the world frame of the
formation (REP-105: world -> <robot>/odom); the controller works in world coordinates.
"""
from __future__ import annotations

import math
from typing import Sequence

from formation_control.core._jit import jitable
from formation_control.core.pose import Pose
from formation_control.core.config.errors import ParameterError

IDENTITY: Pose = (0.0, 0.0, 0.0)


def check_origin(name: str, value: Sequence[float]) -> Pose:
    """``value`` as an odom origin [x m, y m, yaw rad], or :class:`ParameterError`."""
    numbers = [v for v in value if isinstance(v, (int, float)) and not isinstance(v, bool)]
    if len(numbers) != 3 or len(numbers) != len(value) or not all(
            math.isfinite(v) for v in numbers):
        raise ParameterError(name, list(value), 'must be three finite numbers [x, y, yaw] '
                             '(m, m, rad)')
    if max(abs(numbers[0]), abs(numbers[1])) > 1e6 or abs(numbers[2]) > 4.0 * math.pi:
        raise ParameterError(name, list(value), 'x, y within +-1e6 m, yaw within +-4 pi rad')
    return float(numbers[0]), float(numbers[1]), float(numbers[2])


@jitable
def odom_to_world(origin: Pose, x: float, y: float, yaw: float) -> Pose:
    """The pose (x, y [m], yaw [rad]) of the odom frame ``origin`` in the world frame."""
    ox, oy, oyaw = origin
    c, s = math.cos(oyaw), math.sin(oyaw)
    return ox + c * x - s * y, oy + s * x + c * y, yaw + oyaw


def world_to_odom(origin: Pose, x: float, y: float, yaw: float) -> Pose:
    """The inverse of :func:`odom_to_world`."""
    ox, oy, oyaw = origin
    c, s = math.cos(oyaw), math.sin(oyaw)
    dx, dy = x - ox, y - oy
    return c * dx + s * dy, -s * dx + c * dy, yaw - oyaw


class OdomFrames:
    """The world -> odom transforms the formation's controllers announce (``/tf_static``), by
    odom frame: a neighbour's odometry in its own odom frame, seen in the world frame. A frame
    nobody announced is taken as the world frame itself (robot_sim's, whose origin is 0)."""

    def __init__(self, world: str) -> None:
        self.world = world
        self._origins: dict[str, Pose] = {}

    def offer(self, parent: str, child: str, origin: Pose) -> None:
        """A transform ``parent -> child`` [m, m, rad]; kept when ``parent`` is the world."""
        if parent == self.world and child:
            self._origins[child] = origin

    def to_world(self, frame: str, x: float, y: float, yaw: float) -> Pose:
        """The pose (x, y [m], yaw [rad]) given in ``frame``, in the world frame."""
        origin = self._origins.get(frame, IDENTITY)
        if origin == IDENTITY:
            return x, y, yaw
        return odom_to_world(origin, x, y, yaw)
