"""The follower's compiled inputs (:mod:`formation_control.core.hot_path.follower_path`): the
plain messages of its streams through one compiled call each, everything else handed back to
the node's Python path (which refuses, counts and logs as it always did)."""
from __future__ import annotations

import math
import time
from functools import partial
from typing import Any, Callable, Optional, Tuple

import numpy as np

from formation_control.core.hot_path.compiled import load_in_background, python_path_taken
from formation_control.core.hot_path.outcome import DONE
from formation_control.core.hot_path.follower_path import (checked_pose_warm_up,
                                                           lockstep_command_warm_up,
                                                           realtime_odometry_warm_up)
from formation_control.core.inputs.frames import IDENTITY
from formation_control.core.pose import Pose
from formation_control.core.inputs.received import PoseVerdict
from formation_control.nodes.follower.pose_checks import CheckedPose
from formation_control.nodes.follower.strategies import Command
from formation_control.nodes.plumbing.command_output import CommandOutput


class CompiledInputs:
    """The compiled calls of follower ``node`` (a FollowerController: this module is below it),
    and the state they need of it."""

    def __init__(self, node: Any) -> None:
        """The compiled paths (core.hot_path.follower_path), loaded in the background: every
        plain leader pose, and in lockstep every plain own odometry, is checked in one call.
        With the own pose from the odometry itself, no collision avoidance and the command as
        CDR bytes, the command is one call too: in lockstep a step's once its inputs are all
        here, in realtime the plain odometry message's. Every other message, and every
        message before a path is loaded, takes the Python path."""
        self.node = node
        robot, ctrl = node.scenario.robot, node.scenario.controller
        # floats, as every real call passes them (an int would compile another version)
        self.limits = (float(robot.v_max), float(robot.omega_max))
        self.pose: Optional[Callable[..., Any]] = None
        self.odometry: Optional[Callable[..., Any]] = None
        load_in_background(*checked_pose_warm_up(self.limits), partial(setattr, self, 'pose'),
                           self._failed)
        #: lockstep: the own odometry checked by the compiled call (not from TF)
        self.own = node.mode.stepped and not node.from_tf
        #: lockstep: the command of a step in one call (loaded when it can be used)
        self.lockstep: Optional[Callable[..., Any]] = None
        if (node.from_tf or node.neighbours is not None
                or not node.options.now.serialized_publish):
            return
        writer = CommandOutput.writer(node.stamped, f'{node.name}/base_link')
        self.command_bytes = np.frombuffer(writer.encode(*(0,) * (7 if node.stamped else 6)),
                                           np.uint8).copy()
        # (offset of the stamp, -1 unstamped; offset of linear.x .. angular.z)
        self.command_at = ((writer.marks[0], writer.marks[1]) if node.stamped
                           else (-1, writer.marks[0]))
        self.gains = (float(ctrl.eta_v), float(ctrl.eta_omega), float(ctrl.omega_margin))
        if node.mode.stepped:
            load_in_background(*lockstep_command_warm_up(self.command_bytes, self.command_at,
                                                         self.limits, self.gains),
                               self._lockstep_loaded, self._failed)
            return
        load_in_background(*realtime_odometry_warm_up(self.command_bytes, self.command_at,
                                                      self.limits, self.gains),
                           partial(setattr, self, 'odometry'), self._failed)

    def _lockstep_loaded(self, path: Callable[..., Any]) -> None:
        """The lockstep command is in: the schedule computes its steps with it."""
        self.lockstep = path
        self.node.schedule.encoded = self.lockstep_step

    def _failed(self, why: str) -> None:
        self.node.get_logger().warning(f'{self.node.name}: a compiled path did not load ({why}):'
                                       ' its messages take the Python path')

    def plain_pose(self, key: str, data: bytes,
                   odometry: bool) -> Optional[Tuple[int, CheckedPose]]:
        """A pose of input ``key`` ('leader': a PoseStamped as given; 'own': the odometry in
        its odom frame) checked by the compiled call when its stream is under way and no
        episode is open: (stamp [ns], the checked pose), or None: take the Python path."""
        node = self.node
        gate = node.inputs.gates[key]
        if self.pose is None:
            python_path_taken()
            return None
        if node.log.episodes.active or gate.last is None:
            return None
        outcome, stamp, x, y, yaw = self.pose(
            np.frombuffer(data, np.uint8), odometry, node.odom_origin if odometry else IDENTITY,
            gate.last, gate.last_stamp, *self.limits)
        if outcome != DONE:
            return None
        pose = (x, y, yaw)
        gate.last, gate.last_stamp = pose, stamp
        node.inputs.unplaced = False
        return stamp, CheckedPose(pose, PoseVerdict.TAKE)

    def plain_odometry(self, data: bytes) -> bool:
        """The own odometry through the compiled path when its state is plain (a leader that
        is not stale, a stream and a heading under way, no episode open so no line is due);
        True when it was handled (the command published), False: take the Python path."""
        node = self.node
        schedule, law, gate = node.schedule, node.law, node.inputs.gates['own']
        if (node.log.episodes.active or gate.last is None
                or law.heading is None or not node.frames.named):
            return False
        predictor = schedule.predictor   # realtime: a RealtimeSchedule
        if predictor.pose is None or predictor.stale(time.monotonic_ns()):
            return False
        twist = predictor.twist
        last = schedule.last_command_stamp
        ctrl = law.controller
        assert self.odometry is not None
        (outcome, stamp, x, y, yaw, heading, theta_d, _, _) = self.odometry(
            np.frombuffer(data, np.uint8), self.command_bytes, *self.command_at, gate.last,
            gate.last_stamp, node.odom_origin, law.heading, predictor.pose, predictor.stamp,
            twist if twist is not None else (0.0, 0.0), twist is not None,
            -1 if last is None else last, ctrl.theta_d_prev, float(law.slot.radius),
            float(law.slot.angle), self.limits, self.gains, float(ctrl.tau),
            float(ctrl.rate_limit))
        if outcome != DONE:
            return False
        gate.last, gate.last_stamp = (x, y, yaw), stamp
        node.inputs.unplaced = False
        law.heading = heading
        schedule.last_command_stamp = stamp
        ctrl.theta_d_prev = theta_d
        node.cmd_pub.publish(self.command_bytes.tobytes())
        return True

    def lockstep_step(self, stamp: int, leader: Pose, raw: Pose) -> Command:
        """The command of the lockstep step of ``stamp`` [ns] = t_k (``FollowerLaw.command``
        over tau, no collision avoidance) by the compiled call, its CDR bytes with it; the
        law's heading and the memory of (7) move on as the Python law moves them."""
        law = self.node.law
        ctrl = law.controller
        assert self.lockstep is not None
        heading, theta_d, v, omega = self.lockstep(
            leader, raw, math.nan if law.heading is None else law.heading, ctrl.theta_d_prev,
            float(law.slot.radius), float(law.slot.angle), self.limits, self.gains,
            float(ctrl.tau), float(ctrl.rate_limit), self.command_bytes, *self.command_at,
            stamp)
        law.heading = heading
        ctrl.theta_d_prev = theta_d
        return Command(v, omega, stamp, self.command_bytes.tobytes())
