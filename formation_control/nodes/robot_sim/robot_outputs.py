"""What ``robot_sim`` publishes of its state at each odometry stamp: ``odom`` (pose and applied
twist), ``/tf`` (``<robot>/odom -> <robot>/base_link``, every ``tf_every``-th), a thinned
``path``, ``joint_states`` (wheel angles and applied speeds) and ``wheel_commands`` (the
speeds commanded before the clamp), every ``joint_states_every``-th. As CDR bytes packed here,
or with ``serialized_publish:=false`` as message objects of the same content (one object each,
refilled every step: building an Odometry from scratch was a tenth of the CPU of a 20-follower
process)."""
from __future__ import annotations

from functools import partial
from typing import Any, Callable, Optional, Tuple

import numpy as np
from nav_msgs.msg import Odometry, Path
from rclpy.node import Node
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState
from tf2_msgs.msg import TFMessage

from formation_control.core.control.kinematics import DiffDriveState
from formation_control.core.hot_path.compiled import load_in_background
from formation_control.core.hot_path.robot_path import step_and_encode_warm_up
from formation_control.core.inputs.stamps import yaw_quaternion
from formation_control.nodes.plumbing.cdr_writers import (JointStateWriter, OdometryWriter,
                                                          TransformWriter)
from formation_control.nodes.plumbing.messages import stamp_ns
from formation_control.nodes.plumbing.qos import LATCHED_QOS
from formation_control.nodes.plumbing.visuals import (PATH_PERIOD, PathBuffer, TF_QOS, tf_message,
                                                      transform)
from formation_control.core.topics import TF_TOPIC

#: The wheel joints, as a URDF (TurtleBot3, ros2_control's diff_drive_controller) names them.
WHEEL_JOINTS = ('wheel_left_joint', 'wheel_right_joint')


class SimOutputs:
    """The per-step publishers of robot ``name`` on ``node`` (odometry offered with
    ``offered``, the wheel topics with ``state``)."""

    def __init__(self, node: Node, name: str, state: DiffDriveState, offered: QoSProfile,
                 wheel_qos: QoSProfile, serialized: bool, tf_every: int,
                 joint_states_every: int) -> None:
        self.node, self.name = node, name
        self.state = state
        self.serialized = serialized
        self.tf_every, self.joint_states_every = tf_every, joint_states_every
        self.published = 0                    # distinct stamps published
        self.last_stamp = -1
        odom_frame, body_frame = f'{name}/odom', f'{name}/base_link'
        self.odom_pub = node.create_publisher(Odometry, 'odom', offered)
        self.odom_msg = Odometry()
        self.odom_msg.header.frame_id = odom_frame
        self.odom_msg.child_frame_id = body_frame
        # as a URDF names them (the namespace tells the robots apart): applied speeds here, the
        # commanded ones (before the wheel clamp (1)) on wheel_commands
        self.joint_msg = JointState()
        self.joint_msg.name = list(WHEEL_JOINTS)
        self.joint_pub = node.create_publisher(JointState, 'joint_states', wheel_qos)
        self.wheel_cmd_msg = JointState()
        self.wheel_cmd_msg.name = list(WHEEL_JOINTS)
        self.wheel_cmd_pub = node.create_publisher(JointState, 'wheel_commands', wheel_qos)
        # TF (REP-105): <robot>/odom -> <robot>/base_link at the odometry stamps
        self.tf_pub = node.create_publisher(TFMessage, TF_TOPIC, TF_QOS)
        self.tf_msg = tf_message([transform(odom_frame, body_frame, self.odom_msg.header.stamp,
                                            state.x, state.y, state.theta)])
        self.odom_writer = OdometryWriter(odom_frame, body_frame)
        self.tf_writer = TransformWriter(odom_frame, body_frame)
        self.joint_writer = JointStateWriter('', WHEEL_JOINTS)
        self.wheel_cmd_writer = JointStateWriter('', WHEEL_JOINTS, positions=False)
        self.path = PathBuffer(odom_frame)
        self.path_pub = node.create_publisher(Path, 'path', LATCHED_QOS)
        if serialized:
            self._compiled_templates()

    def _compiled_templates(self) -> None:
        """The four messages as templates the compiled step writes into (frames and joint
        names in place), with the offsets of their stamps and doubles; the step loaded in the
        background (until then :attr:`step_and_encode` is None: the Python path)."""
        def template(data: bytes) -> Any:
            return np.frombuffer(data, np.uint8).copy()
        self.odom_bytes = template(self.odom_writer.encode(0, *(0.0,) * 13))
        self.tf_bytes = template(self.tf_writer.encode(0, *(0.0,) * 7))
        self.joint_bytes = template(self.joint_writer.encode(0, (0.0, 0.0), (0.0, 0.0)))
        self.wheel_cmd_bytes = template(self.wheel_cmd_writer.encode(0, (), (0.0, 0.0)))
        self.step_and_encode: Optional[Callable[..., Any]] = None
        load_in_background(*step_and_encode_warm_up(
            (self.odom_bytes, self.tf_bytes, self.joint_bytes, self.wheel_cmd_bytes),
            (self.odom_writer.marks, self.tf_writer.marks, self.joint_writer.marks,
             self.wheel_cmd_writer.marks)), partial(setattr, self, 'step_and_encode'),
            self._failed)

    def _failed(self, why: str) -> None:
        self.node.get_logger().warning(f'{self.name}: the compiled step did not load ({why}):'
                                       ' every step takes the Python path')

    def _state(self) -> Tuple[float, ...]:
        s = self.state       # floats, as the compiled step was compiled for
        return (float(s.x), float(s.y), float(s.theta), float(s.v), float(s.omega),
                float(s.wheels_cmd[0]), float(s.wheels_cmd[1]), float(s.wheels_applied[0]),
                float(s.wheels_applied[1]), float(s.wheel_angle[0]), float(s.wheel_angle[1]))

    def encode_state(self, ns: int, command: Optional[Tuple[float, float]] = None,
                     dt: float = 0.0, wheels: Tuple[float, float, float] = (1.0, 1.0, 1.0)
                     ) -> None:
        """serialized: with ``command`` (v [m/s], omega [rad/s]) the robot's step over ``dt``
        [s] (``wheels``: wheel radius [m], base [m], max wheel speed [rad/s]), then its state at
        ``ns`` into the four templates, in one compiled call."""
        v_cmd, omega_cmd = command if command is not None else (0.0, 0.0)
        assert self.step_and_encode is not None
        (x, y, theta, v, omega, right_cmd, left_cmd, right, left, angle_right,
         angle_left) = self.step_and_encode(
            self._state(), v_cmd, omega_cmd, dt, command is not None, wheels, ns,
            self.odom_bytes, self.odom_writer.marks, self.tf_bytes, self.tf_writer.marks,
            self.joint_bytes, self.joint_writer.marks, self.wheel_cmd_bytes,
            self.wheel_cmd_writer.marks)
        s = self.state
        s.x, s.y, s.theta, s.v, s.omega = x, y, theta, v, omega
        s.wheels_cmd, s.wheels_applied = (right_cmd, left_cmd), (right, left)
        s.wheel_angle[0], s.wheel_angle[1] = angle_right, angle_left

    def step_and_publish(self, ns: int, command: Optional[Tuple[float, float]], dt: float,
                         wheels: Tuple[float, float, float]) -> None:
        """serialized: the step (see :meth:`encode_state`) and the state at ``ns`` [ns]
        published, as :meth:`publish` publishes it."""
        self.encode_state(ns, command, dt, wheels)
        self.odom_pub.publish(self.odom_bytes.tobytes())
        due = self._due(ns)
        if due is None:
            return
        tf_due, path_due, wheels_due = due
        if tf_due:
            self.tf_pub.publish(self.tf_bytes.tobytes())
        s = self.state
        self.path.add_at(ns, s.x, s.y, s.theta)
        if path_due:
            self.path_pub.publish(self.path.cdr())
        if wheels_due:
            self.joint_pub.publish(self.joint_bytes.tobytes())
            self.wheel_cmd_pub.publish(self.wheel_cmd_bytes.tobytes())

    def _due(self, ns: int) -> Optional[Tuple[bool, bool, bool]]:
        """What is due beside the odometry at ``ns`` [ns]: (TF, path, wheel topics), thinned
        by the count of distinct stamps so far; None for the same stamp again (a repeated
        lockstep tick: the odometry only)."""
        if ns == self.last_stamp:
            return None
        self.last_stamp = ns
        count = self.published
        self.published += 1
        return (count % self.tf_every == 0, count % PATH_PERIOD == 0,
                count % self.joint_states_every == 0)

    def publish(self, stamp: Any) -> int:
        """The state at ``stamp`` (a builtin_interfaces/Time); returns the stamp [ns]. The
        same stamp again (a repeated lockstep tick) publishes the odometry only: what a
        controller waits for; TF, path and wheel topics keep one message per stamp, thinned
        the same way on every run."""
        ns = stamp_ns(stamp)
        s = self.state
        qz, qw = yaw_quaternion(s.theta)
        self.odom_pub.publish(self._odometry(stamp, ns, qz, qw))
        due = self._due(ns)
        if due is None:
            return ns
        tf_due, path_due, wheels_due = due
        if tf_due:
            self.tf_pub.publish(self._transform(stamp, ns, qz, qw))
        self.path.add(stamp, s.x, s.y, s.theta)
        if path_due:
            self.path_pub.publish(self.path.msg)
        if not wheels_due:
            return ns
        angle, applied, asked = s.wheel_angle, s.wheels_applied, s.wheels_cmd
        self.joint_pub.publish(self._wheels(self.joint_msg, self.joint_writer, stamp, ns,
                                            (angle[1], angle[0]), (applied[1], applied[0])))
        self.wheel_cmd_pub.publish(self._wheels(self.wheel_cmd_msg, self.wheel_cmd_writer,
                                                stamp, ns, (), (asked[1], asked[0])))
        return ns

    def _odometry(self, stamp: Any, ns: int, qz: float, qw: float) -> Any:
        s = self.state
        if self.serialized:
            return self.odom_writer.encode(ns, s.x, s.y, 0.0, 0.0, 0.0, qz, qw, s.v,
                                           0.0, 0.0, 0.0, 0.0, s.omega)
        odom = self.odom_msg
        odom.header.stamp = stamp
        odom.pose.pose.position.x = s.x
        odom.pose.pose.position.y = s.y
        odom.pose.pose.orientation.z = qz
        odom.pose.pose.orientation.w = qw
        odom.twist.twist.linear.x = s.v
        odom.twist.twist.angular.z = s.omega
        return odom

    def _transform(self, stamp: Any, ns: int, qz: float, qw: float) -> Any:
        s = self.state
        if self.serialized:
            return self.tf_writer.encode(ns, s.x, s.y, 0.0, 0.0, 0.0, qz, qw)
        tf = self.tf_msg.transforms[0]
        tf.header.stamp = stamp
        tf.transform.translation.x = s.x
        tf.transform.translation.y = s.y
        tf.transform.rotation.z = qz
        tf.transform.rotation.w = qw
        return self.tf_msg

    def _wheels(self, msg: JointState, writer: JointStateWriter, stamp: Any, ns: int,
                position: Tuple[float, ...], velocity: Tuple[float, ...]) -> Any:
        """Wheel positions [rad] (none for the commanded speeds) and speeds [rad/s], left then
        right."""
        if self.serialized:
            return writer.encode(ns, position, velocity)
        msg.header.stamp = stamp
        if position:
            msg.position = list(position)
        msg.velocity = list(velocity)
        return msg
