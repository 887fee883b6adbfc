"""virtual_leader: the unicycle at the centre of the formation, tracking x_d(t) with (11), (12).

Publishes its pose (/formation/leader_pose), odometry (/formation/leader/odom), its command
(/formation/leader/cmd_vel, for the checker) and the reference path (/formation/reference_path,
transient local). realtime: a timer at 1/tau; lockstep: one step per /clock tick.
"""
from __future__ import annotations

import json
import math
import os
import time
from typing import Any, List, Optional, Tuple

import numpy as np
from geometry_msgs.msg import PoseStamped, TwistStamped
from nav_msgs.msg import Odometry, Path
from rclpy.node import Node
from rclpy.time import Time
from rosgraph_msgs.msg import Clock
from tf2_msgs.msg import TFMessage

from formation_control.core.controller import TrackingController
from formation_control.core.kinematics import clamp_wheels, unicycle_step
from formation_control.core.node_options import VIRTUAL_LEADER
from formation_control.core.sim import leader_initial_pose
from formation_control.core.stamps import NS_PER_S
from formation_control.core.trajectory import make_trajectory
from formation_control.nodes.cdr import (header_stamp, OdometryWriter, PoseStampedWriter,
                                         TransformWriter, TwistStampedWriter)
from formation_control.nodes.graph import (LEADER_CMD_TOPIC, LEADER_ODOM_TOPIC, LEADER_POSE_TOPIC,
                                           missing_subscriptions, REFERENCE_PATH_TOPIC,
                                           WORLD_FRAME)
from formation_control.nodes.logs import OnceLogger
from formation_control.nodes.messages import ns_to_step, time_msg, yaw_to_quaternion
from formation_control.nodes.parameters import scenario_and_options, scenario_of, StartupError
from formation_control.nodes.qos import (CLOCK_QOS, LATCHED_QOS, qos_monitoring, state_qos,
                                         with_monitoring)
from formation_control.nodes.runtime import run
from formation_control.nodes.visuals import TF_QOS, TF_TOPIC, tf_message, transform


#: The leader's body frame (REP-105 with the formation's prefix).
LEADER_FRAME = 'leader/base_link'

#: realtime: the longest interval [in tau] a late tick integrates over (a stalled process
#: does not teleport the robot).
MAX_REALTIME_STEP = 10.0


class VirtualLeader(Node):
    """The virtual leader (robot 0 of the paper's formation)."""

    OPTIONS = VIRTUAL_LEADER

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('virtual_leader', **kwargs)
        self.options = scenario_and_options(self, self.OPTIONS)
        self.mode = self.options['time_mode']
        self.scenario = scenario_of(self)
        robot, ctrl = self.scenario.robot, self.scenario.controller
        self.tau = ctrl.sample_time
        self.tau_ns = int(round(self.tau * NS_PER_S))
        self.trajectory = make_trajectory(self.scenario.trajectory)
        rate_limit = self.options['theta_d_rate_limit']
        limited = rate_limit == 'on' or (rate_limit == 'auto' and self.mode == 'realtime')
        self.controller = TrackingController(robot.v_max, robot.omega_max, ctrl.eta_v,
                                             ctrl.eta_omega, ctrl.omega_margin, self.tau,
                                             rate_limit=(ctrl.omega_margin if limited
                                                         else math.inf))
        self.x, self.y, self.theta = leader_initial_pose(self.scenario)
        self.v = self.omega = 0.0
        self.step = 0                     # the pose held is the pose at t_step
        self.start_time: Optional[Time] = None     # realtime: t = 0 (first tick)
        self.last_time: Optional[Time] = None

        monitoring = qos_monitoring(self.options, self.mode)
        offered = with_monitoring(state_qos(self.mode), *monitoring)
        self.pose_pub = self.create_publisher(PoseStamped, LEADER_POSE_TOPIC, offered)
        self.odom_pub = self.create_publisher(Odometry, LEADER_ODOM_TOPIC, offered)
        self.cmd_pub = self.create_publisher(TwistStamped, LEADER_CMD_TOPIC, offered)
        self.path_pub = self.create_publisher(Path, REFERENCE_PATH_TOPIC, LATCHED_QOS)
        self.tf_pub = self.create_publisher(TFMessage, TF_TOPIC, TF_QOS)   # world -> leader
        self.path_points = self.options['path_points']
        self.serialized = self.options['serialized_publish']
        self.pose_writer = PoseStampedWriter(WORLD_FRAME)
        self.odom_writer = OdometryWriter(WORLD_FRAME, LEADER_FRAME)
        self.tf_writer = TransformWriter(WORLD_FRAME, LEADER_FRAME)
        self.cmd_writer = TwistStampedWriter(LEADER_FRAME)
        self.wait_for_nodes = self.options['wait_for_nodes']
        self.wait_for_graph = self.options['wait_for_graph']
        self.start_delay = self.options['start_delay']
        self.ready_file = self.options['ready_file']
        if self.ready_file and not os.path.isdir(os.path.dirname(os.path.abspath(
                self.ready_file))):
            raise StartupError(f'ready_file = {self.ready_file!r}: its directory does not exist')
        self.ready_since: Optional[Time] = None
        self.wrote_ready = False
        self.waiting = OnceLogger(self.get_logger().info)
        self.warn = OnceLogger(self.get_logger().warning)
        if self.mode == 'lockstep':
            self._publish_path(0)                    # t = 0 is simulated time 0
        if self.mode == 'lockstep':
            self.create_subscription(Clock, '/clock', self._on_clock, CLOCK_QOS, raw=True)
        else:
            self.create_timer(self.tau, self._on_timer)
        self.get_logger().info(
            f'virtual leader on {self.scenario.trajectory.type} (period '
            f'{self.trajectory.period:g} s) from ({self.x:.3f}, {self.y:.3f}, {self.theta:.3f}), '
            f'tau = {self.tau} s, {self.mode}')

    def _publish_path(self, start_ns: int) -> None:
        """The reference path, stamped with the leader's t = 0 (what ``analyze`` aligns x_d(t)
        with; transient local, so a late recorder still gets it)."""
        t = np.linspace(0.0, self.trajectory.period, self.path_points)
        xs, ys = self.trajectory.position(t)
        headings = self.trajectory.heading(t)
        path = Path()
        path.header.frame_id = WORLD_FRAME
        path.header.stamp = time_msg(start_ns)
        for x, y, yaw in zip(xs, ys, headings):
            pose = PoseStamped()
            pose.header.frame_id = WORLD_FRAME
            pose.pose.position.x = float(x)
            pose.pose.position.y = float(y)
            pose.pose.orientation = yaw_to_quaternion(float(yaw))
            path.poses.append(pose)
        self.path_pub.publish(path)

    # --- one step of the discrete-time contract (README: Time modes) ----------------------
    def _advance(self) -> Tuple[float, float]:
        """Command at t_step from x_d(t_step), clamp, exact step to t_step+1; returns the
        command (v [m/s], omega [rad/s]) before the clamp."""
        gx, gy = (float(v) for v in self.trajectory.position(self.step * self.tau))
        cmd = self.controller.command(gx, gy, self.x, self.y, self.theta)
        robot = self.scenario.robot
        self.v, self.omega, *_ = clamp_wheels(cmd.v, cmd.omega, robot.wheel_radius,
                                              robot.wheel_base, robot.max_wheel_speed)
        self.x, self.y, self.theta = unicycle_step(self.x, self.y, self.theta, self.v,
                                                   self.omega, self.tau)
        self.step += 1
        return cmd.v, cmd.omega

    def _publish_command(self, stamp: int, v: float, omega: float) -> None:
        """The command (v [m/s], omega [rad/s]) computed at ``stamp`` [ns], for the checker."""
        if self.serialized:
            self.cmd_pub.publish(self.cmd_writer.encode(stamp, v, 0.0, 0.0, 0.0, 0.0, omega))
            return
        msg = TwistStamped()
        msg.header.stamp = time_msg(stamp)
        msg.header.frame_id = LEADER_FRAME
        msg.twist.linear.x = v
        msg.twist.angular.z = omega
        self.cmd_pub.publish(msg)

    def _publish_state(self, stamp_ns_value: Optional[int] = None) -> None:
        stamp_value = (stamp_ns_value if stamp_ns_value is not None
                       else self.get_clock().now().nanoseconds)
        if self.serialized:
            half = 0.5 * self.theta
            qz, qw = math.sin(half), math.cos(half)
            x, y = self.x, self.y
            self.pose_pub.publish(self.pose_writer.encode(stamp_value, x, y, 0.0, 0.0, 0.0,
                                                          qz, qw))
            self.odom_pub.publish(self.odom_writer.encode(stamp_value, x, y, 0.0, 0.0, 0.0,
                                                          qz, qw, self.v, 0.0, 0.0, 0.0, 0.0,
                                                          self.omega))
            self.tf_pub.publish(self.tf_writer.encode(stamp_value, x, y, 0.0, 0.0, 0.0, qz,
                                                      qw))
            return
        stamp = time_msg(stamp_value)
        pose = PoseStamped()
        pose.header.stamp = stamp
        pose.header.frame_id = WORLD_FRAME
        pose.pose.position.x = self.x
        pose.pose.position.y = self.y
        pose.pose.orientation = yaw_to_quaternion(self.theta)
        self.pose_pub.publish(pose)
        odom = Odometry()
        odom.header = pose.header
        odom.child_frame_id = LEADER_FRAME
        odom.pose.pose = pose.pose
        odom.twist.twist.linear.x = self.v
        odom.twist.twist.angular.z = self.omega
        self.odom_pub.publish(odom)
        self.tf_pub.publish(tf_message([transform(WORLD_FRAME, LEADER_FRAME, stamp, self.x,
                                                  self.y, self.theta)]))

    def _on_timer(self) -> None:
        """realtime: the leader lives on the wall clock. Its pose is integrated (exactly, (34))
        with the held command over the time that really passed since the last tick, and its
        command is computed from x_d(t) at the real time t, so a late or missed timer tick
        does not put the formation behind the reference."""
        now = self.get_clock().now()
        if self.start_time is None:
            if self.ready_since is None:
                missing = self._missing_subscribers()
                if missing:
                    more = f' and {len(missing) - 3} more' if len(missing) > 3 else ''
                    self.waiting.start('wait', f'waiting before t = 0 for {", ".join(missing[:3])}'
                                       f'{more}')
                    return
                self.ready_since = now
            if self.wait_for_graph and \
                    (now - self.ready_since).nanoseconds < self.start_delay * NS_PER_S:
                return
            self.waiting.clear('wait')
            self.get_logger().info('realtime start: t = 0')
            self.start_time = self.last_time = now
            self._publish_path(now.nanoseconds)
            self._started(now.nanoseconds)
        dt = None
        if self.step > 0:
            assert self.last_time is not None
            dt = (now - self.last_time).nanoseconds / NS_PER_S
            dt = min(max(dt, 0.0), MAX_REALTIME_STEP * self.tau)
            self.x, self.y, self.theta = unicycle_step(self.x, self.y, self.theta, self.v,
                                                       self.omega, dt)
            self.last_time = now
        t = (now - self.start_time).nanoseconds / NS_PER_S
        stamp = now.nanoseconds
        self._publish_state(stamp)
        gx, gy = (float(v) for v in self.trajectory.position(t))
        # (7) over the interval that really passed (at least tau / 2)
        cmd = self.controller.command(gx, gy, self.x, self.y, self.theta,
                                      None if dt is None else max(dt, 0.5 * self.tau))
        robot = self.scenario.robot
        self.v, self.omega, *_ = clamp_wheels(cmd.v, cmd.omega, robot.wheel_radius,
                                              robot.wheel_base, robot.max_wheel_speed)
        self._publish_command(stamp, cmd.v, cmd.omega)
        self.step += 1

    def _missing_subscribers(self) -> List[str]:
        """realtime: what must listen before t = 0 (see ``missing_subscriptions``)."""
        if not self.wait_for_graph:
            return []
        return missing_subscriptions(self, self.scenario.follower_names, self.wait_for_nodes)

    def _started(self, stamp_ns: int) -> None:
        """t = 0: write ``ready_file`` (once, atomically: a reader never sees half of it)."""
        if not self.ready_file or self.wrote_ready:
            return
        self.wrote_ready = True
        text = json.dumps({'t0_stamp_ns': stamp_ns, 'wall_time': time.time(),
                           'time_mode': self.mode}) + '\n'
        part = f'{self.ready_file}.part'
        try:
            with open(part, 'w') as out:
                out.write(text)
            os.replace(part, self.ready_file)
        except OSError as exc:
            self.get_logger().error(f'cannot write ready_file {self.ready_file}: '
                                    f'{exc.strerror or exc}')

    def _on_clock(self, data: bytes) -> None:
        """A /clock tick as CDR bytes (only its time is read, see nodes.cdr)."""
        stamp = header_stamp(data)
        if stamp < 0:
            return
        tick = ns_to_step(stamp, self.tau_ns)
        if tick < self.step:
            return                                   # an old tick
        if tick > self.step + 1:
            # the lockstep clock advances one step at a time: a leap is not its tick (and
            # following it would compute every step in between in this callback)
            self.warn.start('bad_clock', f'refused a /clock tick at step {tick} (the leader is '
                            f'at step {self.step}): not from the lockstep clock')
            return
        self.warn.clear('bad_clock')
        if tick == 0 and self.step == 0:
            self._started(0)
        while self.step < tick:                      # exactly one step
            v, omega = self._advance()
            self._publish_command((self.step - 1) * self.tau_ns, v, omega)
        self._publish_state(self.step * self.tau_ns)  # (re)publish pose at t_tick


def main(args: Optional[List[str]] = None) -> None:
    run(VirtualLeader, args)


if __name__ == '__main__':
    main()
