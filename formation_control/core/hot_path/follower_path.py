"""follower_controller's hot paths as compiled calls: a received pose checked (the leader's,
or the own odometry in lockstep); and in realtime the own odometry to the command in one call:
the CDR bytes of the own odometry and the follower's state in; the command's CDR bytes written
and the new state out.

In lockstep, the command of a step whose inputs are all here in one call too: the command's CDR
bytes written and the law's new state out.

It is the Python path of ``nodes.follower`` (read, check, frame, stream, heading, the leader
carried to the stamp, (7), (36), (40), (41), the command) for the plain message: the same
``core`` functions in the same order, so the same bits. Anything not plain returns its
:class:`formation_control.core.hot_path.outcome.Outcome` with nothing changed.
"""
from __future__ import annotations

import math
from typing import Any, Callable, Sequence, Tuple

import numpy as np

from formation_control.core._jit import jitable
from formation_control.core.control.controller import (measured_interval, tracking_command,
                                                       unwrap_against)
from formation_control.core.control.leader_predictor import carried_forward
from formation_control.core.control.slots import slot_goal
from formation_control.core.hot_path.outcome import DONE, NO_MESSAGE, NOT_PLAIN
from formation_control.core.hot_path.received_pose import received_pose
from formation_control.core.inputs.frames import odom_to_world
from formation_control.core.inputs.received import stream_motion
from formation_control.core.wire.cdr import put_f64, put_stamp


@jitable
def checked_pose(data: Any, odometry: bool, origin: Tuple[float, float, float],
                 last: Tuple[float, float, float], last_stamp: int, v_max: float,
                 omega_max: float) -> Tuple[int, int, float, float, float]:
    """A received pose through the follower's input check (``PoseInputs.checked``) when it is
    plainly the next of its stream: (outcome, stamp [ns], x, y, yaw [world: m, m, rad]).

    ``odometry``: a nav_msgs/Odometry in the robot's odom frame at ``origin`` [m, m, rad]
    (the own odometry), else a geometry_msgs/PoseStamped taken as given (the leader's);
    ``last``, ``last_stamp``: the stream's last pose [m, m, rad] and stamp [ns]
    (``PoseGate``) for a robot of ``v_max`` [m/s], ``omega_max`` [rad/s]."""
    outcome, stamp, x, y, yaw = received_pose(data, odometry)
    if outcome != DONE:
        return outcome, stamp, x, y, yaw
    if origin[0] != 0.0 or origin[1] != 0.0 or origin[2] != 0.0:      # odom frame -> world
        x, y, yaw = odom_to_world(origin, x, y, yaw)
    dt, jumped = stream_motion(last, last_stamp, (x, y, yaw), stamp, v_max, omega_max)
    if jumped or dt == 0.0:
        return NOT_PLAIN, stamp, x, y, yaw
    return DONE, stamp, x, y, yaw


def realtime_odometry(data: Any, command: Any, command_stamp_at: int, command_doubles_at: int,
                      own: Tuple[float, float, float], own_stamp: int,
                      origin: Tuple[float, float, float], heading: float,
                      leader: Tuple[float, float, float], leader_stamp: int,
                      leader_twist: Tuple[float, float], has_twist: bool,
                      last_command_stamp: int, theta_d_prev: float,
                      slot_radius: float, slot_angle: float,
                      limits: Tuple[float, float], gains: Tuple[float, float, float],
                      tau: float, rate_limit: float
                      ) -> Tuple[int, int, float, float, float, float, float, float, float]:
    """One own odometry message of a realtime follower.

    Parameters
    ----------
    data : uint8 array
        The odometry's CDR bytes.
    command : uint8 array
        The cmd_vel template (frames written); the stamp at ``command_stamp_at`` (-1: an
        unstamped Twist) and linear.x .. angular.z at ``command_doubles_at`` are written.
    own, own_stamp
        The last pose of the own odometry stream in the world frame [m, m, rad] and its stamp
        [ns] (``PoseGate.last``, ``last_stamp``).
    origin
        ``odom_origin``: the robot's odom frame in the world [m, m, rad].
    heading
        The continuous heading so far [rad].
    leader, leader_stamp, leader_twist, has_twist
        The newest leader pose [m, m, rad], its stamp [ns], and its twist (v [m/s], omega
        [rad/s]) when known (``LeaderPredictor``).
    last_command_stamp
        The stamp [ns] of the last command, -1 when none: the interval of (7).
    theta_d_prev
        The memory of (7) [rad] (NaN: none).
    slot_radius, slot_angle
        The slot (35) R_f [m], alpha_i [rad].
    limits, gains, tau, rate_limit
        (v_max [m/s], omega_max [rad/s]); (eta_v [1/m], eta_omega [1/rad], Omega_max [rad/s]);
        the sample time [s]; the bound on theta_d_hat [rad/s].

    Returns
    -------
    (outcome, stamp [ns], x, y, yaw [world, m, m, rad], heading [rad], theta_d [rad],
     v [m/s], omega [rad/s])
    """
    outcome, stamp, x, y, yaw = checked_pose(data, True, origin, own, own_stamp, limits[0],
                                             limits[1])
    if outcome != DONE:
        return outcome, stamp, x, y, yaw, heading, theta_d_prev, 0.0, 0.0
    new_heading = unwrap_against(yaw, heading)           # a continuous heading
    goal_of = (carried_forward(leader, leader_stamp, leader_twist, stamp, tau) if has_twist
               else leader)
    step = measured_interval(stamp, last_command_stamp, tau) if last_command_stamp >= 0 else tau
    theta_d, v, omega = slot_command(goal_of, x, y, new_heading, theta_d_prev, step,
                                     slot_radius, slot_angle, limits, gains, rate_limit,
                                     command, command_stamp_at, command_doubles_at, stamp)
    return DONE, stamp, x, y, yaw, new_heading, theta_d, v, omega


def lockstep_command(leader: Tuple[float, float, float], own: Tuple[float, float, float],
                     heading: float, theta_d_prev: float, slot_radius: float,
                     slot_angle: float, limits: Tuple[float, float],
                     gains: Tuple[float, float, float], tau: float, rate_limit: float,
                     command: Any, command_stamp_at: int, command_doubles_at: int,
                     stamp: int) -> Tuple[float, float, float, float]:
    """The command of one lockstep step (``FollowerLaw.command`` without collision
    avoidance, over tau): the leader pose and the own pose of t_k [m, m, rad; the own yaw as
    received], the continuous heading so far [rad] (NaN: none yet), the memory of (7) [rad];
    the other arguments as :func:`realtime_odometry` takes them. The command's CDR bytes are
    written into ``command``, stamped ``stamp`` [ns] = t_k.

    Returns (heading [rad], theta_d [rad], v [m/s], omega [rad/s])."""
    yaw = own[2]
    new_heading = yaw if math.isnan(heading) else unwrap_against(yaw, heading)
    theta_d, v, omega = slot_command(leader, own[0], own[1], new_heading, theta_d_prev, tau,
                                     slot_radius, slot_angle, limits, gains, rate_limit,
                                     command, command_stamp_at, command_doubles_at, stamp)
    return new_heading, theta_d, v, omega


@jitable
def slot_command(leader: Tuple[float, float, float], x: float, y: float, heading: float,
                 theta_d_prev: float, step: float, slot_radius: float, slot_angle: float,
                 limits: Tuple[float, float], gains: Tuple[float, float, float],
                 rate_limit: float, command: Any, command_stamp_at: int,
                 command_doubles_at: int, stamp: int) -> Tuple[float, float, float]:
    """The command towards the slot goal (36) of ``leader`` from the pose (x, y [m],
    ``heading`` continuous [rad]) over ``step`` [s], written into ``command`` as
    :func:`realtime_odometry` says: (theta_d [rad], v [m/s], omega [rad/s])."""
    goal_x, goal_y = slot_goal(leader[0], leader[1], leader[2], slot_radius, slot_angle)
    v, omega, _, _, theta_d, _ = tracking_command(                # (40), (41)
        goal_x, goal_y, x, y, heading, theta_d_prev, limits[0], limits[1], gains[0],
        gains[1], gains[2], step, rate_limit)
    if command_stamp_at >= 0:
        put_stamp(command, command_stamp_at, stamp)
    put_f64(command, command_doubles_at, v)
    put_f64(command, command_doubles_at + 40, omega)
    return theta_d, v, omega


_ORIGIN = (0.0, 0.0, 0.0)


def checked_pose_warm_up(limits: Tuple[float, float] = (1.0, 1.0)
                         ) -> Tuple[Callable[..., Any], Sequence[Any]]:
    """:func:`checked_pose` and arguments of the types of the node's calls (for a warm-up)."""
    return checked_pose, (NO_MESSAGE, False, _ORIGIN, _ORIGIN, 0, *limits)


def _warm_up_template(command: Any) -> Any:
    """A copy of the node's command template to write into (a blank Twist-sized one when
    None): a warm-up never writes into the node's own."""
    return np.zeros(52, np.uint8) if command is None else command.copy()


def lockstep_command_warm_up(command: Any = None, command_at: Tuple[int, int] = (-1, 4),
                             limits: Tuple[float, float] = (1.0, 1.0),
                             gains: Tuple[float, float, float] = (1.0, 1.0, 0.5)
                             ) -> Tuple[Callable[..., Any], Sequence[Any]]:
    """:func:`lockstep_command` and arguments of the types of the node's calls (``command``:
    as :func:`realtime_odometry_warm_up` takes it)."""
    return lockstep_command, (_ORIGIN, _ORIGIN, 0.0, 0.0, 0.0, 0.0, limits, gains, 0.01, 1.0,
                              _warm_up_template(command), *command_at, 0)


def realtime_odometry_warm_up(command: Any = None, command_at: Tuple[int, int] = (-1, 4),
                              limits: Tuple[float, float] = (1.0, 1.0),
                              gains: Tuple[float, float, float] = (1.0, 1.0, 0.5)
                              ) -> Tuple[Callable[..., Any], Sequence[Any]]:
    """:func:`realtime_odometry` and arguments of the types of the node's calls (``command``:
    a writable template, a copy of which is written)."""
    return realtime_odometry, (NO_MESSAGE, _warm_up_template(command), *command_at, _ORIGIN, 0,
                               _ORIGIN, 0.0, _ORIGIN, 0, (0.0, 0.0), False, -1, 0.0, 0.0, 0.0,
                               limits, gains, 0.01, 1.0)
