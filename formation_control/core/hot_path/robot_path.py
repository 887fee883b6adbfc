"""robot_sim's hot paths as compiled calls: a stamped command's CDR bytes read and checked; one
step of the robot (the wheel clamp (1), the exact step (34)) and its state written as the CDR
bytes of ``odom``, ``/tf``, ``joint_states`` and ``wheel_commands``.

The same ``core`` functions the Python path calls (``DiffDriveState.step``, ``command_problem``,
``SimOutputs``' writers), in the same order: the same bits.
"""
from __future__ import annotations

from typing import Any, Callable, Sequence, Tuple

import numpy as np

from formation_control.core.control.kinematics import drive_step
from formation_control.core.hot_path.outcome import DONE, NO_MESSAGE, NOT_READ, REFUSED
from formation_control.core.inputs.received import command_usable, stamp_usable
from formation_control.core.inputs.stamps import yaw_quaternion
from formation_control.core.wire.cdr import f64_at, header_doubles, put_f64, put_stamp

#: The robot's state as the compiled step takes and returns it (DiffDriveState's fields).
STATE_FIELDS = ('x', 'y', 'theta', 'v', 'omega', 'wheel_right_cmd', 'wheel_left_cmd',
                'wheel_right', 'wheel_left', 'angle_right', 'angle_left')


def stamped_command(data: Any, v_limit: float, omega_limit: float
                    ) -> Tuple[int, int, float, float]:
    """A geometry_msgs/TwistStamped command: (outcome, stamp [ns], v [m/s], omega [rad/s]).
    REFUSED when its stamp or its values cannot be used (``stamp_problem``,
    ``command_problem`` with the wheel limits ``v_limit``, ``omega_limit`` of (3))."""
    stamp, at = header_doubles(data, 6)
    if at < 0:
        return NOT_READ, 0, 0.0, 0.0
    v, omega = f64_at(data, at), f64_at(data, at + 40)
    if not (stamp_usable(stamp) and command_usable(v, omega, v_limit, omega_limit)):
        return REFUSED, stamp, v, omega
    return DONE, stamp, v, omega


def step_and_encode(state: Tuple[float, float, float, float, float, float, float, float,
                                 float, float, float],
                    v_cmd: float, omega_cmd: float, dt: float, integrate: bool,
                    wheels: Tuple[float, float, float], stamp: int,
                    odom: Any, odom_at: Tuple[int, int, int], tf: Any, tf_at: Tuple[int, int],
                    joints: Any, joints_at: Tuple[int, int, int], wheel_cmds: Any,
                    wheel_cmds_at: Tuple[int, int]) -> Tuple[float, float, float, float, float,
                                                             float, float, float, float, float,
                                                             float]:
    """With ``integrate``: hold (v_cmd [m/s], omega_cmd [rad/s]) for ``dt`` [s], the wheel
    speeds clipped (1) (``wheels``: wheel radius [m], wheel base [m], max wheel speed
    [rad/s]), then the exact step (34): ``drive_step``, as ``DiffDriveState.step``. Then the
    state at ``stamp`` [ns] into the templates ``odom``, ``tf``, ``joints`` (wheel angles
    [rad] and applied speeds [rad/s], left then right), ``wheel_cmds`` (commanded speeds):
    their stamps and doubles at the ``*_at`` offsets. Returns the state (:data:`STATE_FIELDS`)."""
    (x, y, theta, v, omega, right_cmd, left_cmd, right, left,
     angle_right, angle_left) = state
    if integrate:
        (x, y, theta, v, omega, right_cmd, left_cmd, right, left, angle_right,
         angle_left) = drive_step(x, y, theta, angle_right, angle_left, v_cmd, omega_cmd, dt,
                                  wheels[0], wheels[1], wheels[2])
    qz, qw = yaw_quaternion(theta)
    put_stamp(odom, odom_at[0], stamp)
    pose, twist = odom_at[1], odom_at[2]          # pose.pose, twist.twist
    put_f64(odom, pose, x)
    put_f64(odom, pose + 8, y)
    put_f64(odom, pose + 40, qz)
    put_f64(odom, pose + 48, qw)
    put_f64(odom, twist, v)
    put_f64(odom, twist + 40, omega)
    put_stamp(tf, tf_at[0], stamp)
    put_f64(tf, tf_at[1], x)
    put_f64(tf, tf_at[1] + 8, y)
    put_f64(tf, tf_at[1] + 40, qz)
    put_f64(tf, tf_at[1] + 48, qw)
    put_stamp(joints, joints_at[0], stamp)
    put_f64(joints, joints_at[1], angle_left)
    put_f64(joints, joints_at[1] + 8, angle_right)
    put_f64(joints, joints_at[2], left)
    put_f64(joints, joints_at[2] + 8, right)
    put_stamp(wheel_cmds, wheel_cmds_at[0], stamp)
    put_f64(wheel_cmds, wheel_cmds_at[1], left_cmd)
    put_f64(wheel_cmds, wheel_cmds_at[1] + 8, right_cmd)
    return (x, y, theta, v, omega, right_cmd, left_cmd, right, left, angle_right, angle_left)


def stamped_command_warm_up(limits: Tuple[float, float] = (1.0, 1.0)
                            ) -> Tuple[Callable[..., Any], Sequence[Any]]:
    """:func:`stamped_command` and arguments of the types of the node's calls."""
    return stamped_command, (NO_MESSAGE, *limits)


def step_and_encode_warm_up(templates: Sequence[Any] = (), marks: Sequence[Any] = ()
                            ) -> Tuple[Callable[..., Any], Sequence[Any]]:
    """:func:`step_and_encode` and arguments of the types of the node's calls: the four
    templates (odom, TF, joints, wheel commands; copies are written) and their offsets."""
    buffers = [t.copy() for t in templates] or [np.zeros(400, np.uint8) for _ in range(4)]
    offsets = list(marks) or [(4, 40, 448), (8, 60), (4, 80, 104), (4, 80)]
    return step_and_encode, ((0.0,) * len(STATE_FIELDS), 0.0, 0.0, 0.0, False,
                             (1.0, 1.0, 1.0), 0, buffers[0], offsets[0], buffers[1], offsets[1],
                             buffers[2], offsets[2], buffers[3], offsets[3])
