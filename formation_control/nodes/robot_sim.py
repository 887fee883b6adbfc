"""robot_sim: one simulated differential-drive robot, kinematics (34) with wheel clamping (1).

Holds the last cmd_vel over each sample period, clips the wheel speeds to max_wheel_speed,
integrates with the exact step and publishes ``odom`` (pose + applied twist), ``joint_states``
(``wheel_left_joint``, ``wheel_right_joint``: wheel angles and applied speeds),
``wheel_commands`` (the same joints, the commanded speeds before the clamp), ``/tf`` and a
thinned ``path``. realtime: a timer at 1/tau, a command older than ``cmd_vel_timeout`` stops the
robot. lockstep: the command stamped t_k moves the pose from t_k to t_k+1, published on the
/clock tick t_k+1. The robot follows only commands that answer its own odometry
(``cmd_vel_source``).
"""
from __future__ import annotations

from typing import Any, Callable, Dict, List, Optional, Set, Tuple

from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry, Path
from rclpy.clock import Clock as RclClock, ClockType
from rclpy.node import Node
from rclpy.time import Time
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from tf2_msgs.msg import TFMessage

from formation_control.core.inputs import StateEcho, command_problem, stamp_problem
from formation_control.core.kinematics import clamp_wheels, clip_wheel_speed, unicycle_step
from formation_control.core.node_options import ROBOT_SIM
from formation_control.core.stamps import NS_PER_S, yaw_quaternion
from formation_control.nodes.cdr import (header_stamp, JointStateWriter, OdometryWriter,
                                         TransformWriter, twist_stamped)
from formation_control.nodes.graph import UNKNOWN_NODE
from formation_control.nodes.logs import OnceLogger
from formation_control.nodes.messages import ns_to_step, stamp_ns, time_msg
from formation_control.nodes.parameters import scenario_and_options, scenario_of, StartupError
from formation_control.nodes.qos import (CLOCK_QOS, control_qos, LATCHED_QOS, qos_monitoring,
                                         state_qos, with_monitoring)
from formation_control.nodes.runtime import run
from formation_control.nodes.visuals import (PATH_PERIOD, PathBuffer, TF_QOS, TF_TOPIC,
                                             tf_message, transform)

#: The wheel joints, as a URDF (TurtleBot3, ros2_control's diff_drive_controller) names them.
WHEEL_JOINTS = ('wheel_left_joint', 'wheel_right_joint')

#: joint_states_every = 0 (the default): every step up to this many followers ...
JOINT_STATES_ALL_UP_TO = 10
#: ... and every this many steps in a larger formation.
JOINT_STATES_LARGE_EVERY = 10

#: realtime: the longest interval [in tau] a late tick integrates over.
MAX_REALTIME_STEP = 10.0


class RobotSim(Node):
    """Simulated robot in namespace /<name>."""

    OPTIONS = ROBOT_SIM

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('robot_sim', **kwargs)
        default_name = self.get_namespace().strip('/').split('/')[-1]
        self.options = scenario_and_options(self, self.OPTIONS, {'robot_name': default_name})
        self.mode = self.options['time_mode']
        self.stamped = self.options['cmd_vel_stamped']
        self.cmd_source = self.options['cmd_vel_source']
        # lockstep follows only answers: a step's command must be the one of that step
        self.follow_any = self.cmd_source == 'any' and self.mode == 'realtime'
        self.cmd_timeout = self.options['cmd_vel_timeout']
        self.joint_states_every = self.options['joint_states_every']
        self.tf_every = self.options['tf_every']
        self.published = 0
        self.name = self.options['robot_name']
        self.scenario = scenario_of(self)
        followers = self.scenario.follower_names
        large = len(followers) > JOINT_STATES_ALL_UP_TO
        if self.joint_states_every == 0:
            self.joint_states_every = JOINT_STATES_LARGE_EVERY if large else 1
        if self.name not in followers:
            raise StartupError(f'robot_name = {self.name!r}: not in formation.followers '
                               f'{list(followers)} (run in namespace /<follower>)')
        if self.mode == 'lockstep' and not self.stamped:
            raise StartupError('cmd_vel_stamped = False: lockstep needs stamped commands')
        index = followers.index(self.name)
        assert self.scenario.formation is not None          # it has followers
        self.x, self.y, self.theta = self.scenario.formation.initial_poses[index]
        robot = self.scenario.robot
        self.robot = robot
        self.tau = self.scenario.controller.sample_time
        self.tau_ns = int(round(self.tau * NS_PER_S))
        self.v = self.omega = 0.0                     # applied over the last step
        self.wheels_cmd = (0.0, 0.0)
        self.wheels_applied = (0.0, 0.0)
        self.wheel_angle = [0.0, 0.0]
        self.warn = OnceLogger(self.get_logger().warning)
        self.echo = StateEcho()
        self.dropped = {'refused': 0, 'foreign': 0}     # commands not applied, by reason
        self.foreign_nodes: Set[str] = set()
        # realtime
        self.command: Tuple[float, float] = (0.0, 0.0)
        self.command_time: Optional[Time] = None
        self.started = False
        self.last_tick: Optional[Time] = None
        self.step_seconds = self.tau                  # dt of the next step [s]
        # lockstep: pose held is at t_step; commands by step
        self.step = 0
        self.pending: Dict[int, Any] = {}
        self.tick = -1

        offered = with_monitoring(state_qos(self.mode), *qos_monitoring(self.options, self.mode))
        self.odom_pub = self.create_publisher(Odometry, 'odom', offered)
        self.odom_msg = Odometry()
        self.odom_msg.header.frame_id = f'{self.name}/odom'
        self.odom_msg.child_frame_id = f'{self.name}/base_link'
        self.joint_msg = JointState()
        # as a URDF names them (the namespace tells the robots apart): applied speeds here, the
        # commanded ones (before the wheel clamp (1)) on wheel_commands
        self.joint_msg.name = list(WHEEL_JOINTS)
        self.joint_pub = self.create_publisher(JointState, 'joint_states', state_qos(self.mode))
        self.wheel_cmd_msg = JointState()
        self.wheel_cmd_msg.name = list(WHEEL_JOINTS)
        self.wheel_cmd_pub = self.create_publisher(JointState, 'wheel_commands',
                                                   state_qos(self.mode))
        # TF (REP-105): <robot>/odom -> <robot>/base_link at every odometry stamp
        self.tf_pub = self.create_publisher(TFMessage, TF_TOPIC, TF_QOS)
        self.tf_msg = tf_message([transform(
            self.odom_msg.header.frame_id, self.odom_msg.child_frame_id,
            self.odom_msg.header.stamp, self.x, self.y, self.theta)])
        self.serialized = self.options['serialized_publish']
        self.odom_writer = OdometryWriter(self.odom_msg.header.frame_id,
                                          self.odom_msg.child_frame_id)
        self.tf_writer = TransformWriter(self.odom_msg.header.frame_id,
                                         self.odom_msg.child_frame_id)
        self.joint_writer = JointStateWriter('', WHEEL_JOINTS)
        self.wheel_cmd_writer = JointStateWriter('', WHEEL_JOINTS, positions=False)
        self.path = PathBuffer(self.odom_msg.header.frame_id)
        self.path_pub = self.create_publisher(Path, 'path', LATCHED_QOS)
        if self.stamped:    # raw: read from the CDR bytes (formation_control.nodes.cdr)
            self.create_subscription(TwistStamped, 'cmd_vel', self._on_cmd_stamped,
                                     control_qos(self.mode), raw=True)
        else:
            self.create_subscription(Twist, 'cmd_vel', self._on_cmd, control_qos(self.mode))
        self.cmd_topic = self.resolve_topic_name('cmd_vel')
        self.create_timer(1.0, self._check_cmd_type,
                          clock=RclClock(clock_type=ClockType.STEADY_TIME))
        # the time mode, chosen here once: what drives a step and what a command does
        self._hold: Callable[[Tuple[float, float], Optional[int]], None]
        if self.mode == 'lockstep':
            self._hold = self._lockstep_hold
            self.create_subscription(Clock, '/clock', self._on_clock, CLOCK_QOS, raw=True)
        else:
            self._hold = self._realtime_hold
            self.create_timer(self.tau, self._on_timer)
        self.get_logger().info(
            f'{self.name}: start ({self.x:.3f}, {self.y:.3f}, {self.theta:.3f}), wheel limit '
            f'{robot.max_wheel_speed:g} rad/s, tau = {self.tau} s, {self.mode}, cmd_vel '
            f'{"TwistStamped" if self.stamped else "Twist"}')

    # --- input -----------------------------------------------------------------------------
    def _valid(self, v: float, omega: float) -> bool:
        problem = command_problem(v, omega, self.robot.wheel_limit_linear_speed,
                                  self.robot.wheel_limit_angular_speed)
        if problem is not None:
            self.dropped['refused'] += 1
            self.warn.start('bad_cmd', f'{self.name}: refused cmd_vel v = {v}, omega = {omega} '
                            f'({problem}); the robot stops until a valid command')
            return False
        self.warn.clear('bad_cmd', f'{self.name}: valid cmd_vel again',
                        self.get_logger().info)
        return True

    def _on_cmd_stamped(self, data: bytes) -> None:
        stamp, v, _, _, _, _, omega = twist_stamped(data)
        self._take(float(v), float(omega), stamp)

    def _on_cmd(self, msg: Twist) -> None:
        """An unstamped command (cmd_vel_stamped:=false; realtime only)."""
        self._take(float(msg.linear.x), float(msg.angular.z), None)

    def _from_own_controller(self, stamp: int) -> bool:
        """A stamped command answers one of this robot's odometry stamps (``cmd_vel_source``
        answer): anything else is another publisher's, dropped and reported."""
        if stamp_problem(stamp) is not None:
            verdict = 'foreign'
        elif self.follow_any:
            return True
        else:
            verdict = self.echo.classify(stamp)
        if verdict == 'own':
            return True
        if verdict == 'repeat':
            return False        # answered already (a lockstep resend): the first one counts
        self.dropped['foreign'] += 1
        self.warn.start('foreign_cmd', f'{self.name}: dropped a cmd_vel that answers none of '
                        f'this robot\'s odometry (stamp {stamp / NS_PER_S:.9f} s): another '
                        f'publisher on {self.cmd_topic}; this robot follows its own controller '
                        'only (cmd_vel_source:=any to follow every publisher)')
        return False

    def _take(self, v: float, omega: float, stamp: Optional[int]) -> None:
        if stamp is not None and not self._from_own_controller(stamp):
            return
        self._hold((v, omega) if self._valid(v, omega) else (0.0, 0.0), stamp)

    def _lockstep_hold(self, command: Tuple[float, float], stamp: Optional[int]) -> None:
        """lockstep: the command of the current step (the first one wins), then step."""
        assert stamp is not None                  # lockstep needs stamped commands
        k = ns_to_step(stamp, self.tau_ns)
        if k == self.step and k not in self.pending:   # only the current step: bounded
            self.pending[k] = command
        self._lockstep_advance()

    def _realtime_hold(self, command: Tuple[float, float], stamp: Optional[int]) -> None:
        """realtime: held until the next one, or until cmd_vel_timeout."""
        self.command = command
        self.command_time = self.get_clock().now()

    def _check_cmd_type(self) -> None:
        expected = 'geometry_msgs/msg/TwistStamped' if self.stamped else 'geometry_msgs/msg/Twist'
        infos = self.get_publishers_info_by_topic(self.cmd_topic)
        others = {info.topic_type for info in infos if info.topic_type != expected}
        nodes = {f'{info.node_namespace.rstrip("/")}/{info.node_name}' for info in infos
                 if info.node_name != UNKNOWN_NODE}     # not yet named: look again later
        own = f'{self.get_namespace().rstrip("/")}/follower_controller'
        for node in sorted(nodes - {own} - self.foreign_nodes):
            self.foreign_nodes.add(node)
            self.get_logger().warning(f'{self.name}: {node} publishes on {self.cmd_topic} '
                                      f'too; this robot follows only commands that answer its '
                                      'odometry' if self.cmd_source == 'answer' and self.stamped
                                      else f'{self.name}: {node} publishes on '
                                      f'{self.cmd_topic} too; every publisher is followed')
        if others:
            self.warn.start('cmd_type', f'{self.name}: a publisher on {self.cmd_topic} sends '
                            f'{", ".join(sorted(others))}, but this robot expects {expected} '
                            f'(cmd_vel_stamped:={str(not self.stamped).lower()} to switch); '
                            'those messages are ignored')
        else:
            self.warn.clear('cmd_type')

    # --- one step --------------------------------------------------------------------------
    def _integrate(self, v_cmd: float, omega_cmd: float) -> None:
        r = self.robot
        self.v, self.omega, wr, wl, _ = clamp_wheels(v_cmd, omega_cmd, r.wheel_radius,
                                                     r.wheel_base, r.max_wheel_speed)
        self.wheels_cmd = (wr, wl)
        self.wheels_applied = (clip_wheel_speed(wr, r.max_wheel_speed),
                               clip_wheel_speed(wl, r.max_wheel_speed))
        dt = self.step_seconds
        self.wheel_angle[0] += self.wheels_applied[0] * dt
        self.wheel_angle[1] += self.wheels_applied[1] * dt
        self.x, self.y, self.theta = unicycle_step(self.x, self.y, self.theta, self.v,
                                                   self.omega, dt)

    def _publish(self, stamp: Any) -> None:
        """The state at ``stamp``: odometry, TF (every ``tf_every``-th), the path now and
        then, the wheel states (every ``joint_states_every``-th); as CDR bytes, or with
        ``serialized_publish:=false`` as message objects of the same content."""
        ns = stamp_ns(stamp)
        self.echo.published(ns)
        qz, qw = yaw_quaternion(self.theta)
        self.odom_pub.publish(self._odometry(stamp, ns, qz, qw))
        if self.published % self.tf_every == 0:
            self.tf_pub.publish(self._transform(stamp, ns, qz, qw))
        self.path.add(stamp, self.x, self.y, self.theta)
        if self.published % PATH_PERIOD == 0:
            self.path_pub.publish(self.path.msg)
        self.published += 1
        if (self.published - 1) % self.joint_states_every:
            return
        angle, applied, asked = self.wheel_angle, self.wheels_applied, self.wheels_cmd
        self.joint_pub.publish(self._wheels(self.joint_msg, self.joint_writer, stamp, ns,
                                            (angle[1], angle[0]), (applied[1], applied[0])))
        self.wheel_cmd_pub.publish(self._wheels(self.wheel_cmd_msg, self.wheel_cmd_writer,
                                                stamp, ns, (), (asked[1], asked[0])))

    # one message object each, refilled every step (publish serialises at once): building an
    # Odometry from scratch was a tenth of the CPU of a 20-follower process
    def _odometry(self, stamp: Any, ns: int, qz: float, qw: float) -> Any:
        if self.serialized:
            return self.odom_writer.encode(ns, self.x, self.y, 0.0, 0.0, 0.0, qz, qw, self.v,
                                           0.0, 0.0, 0.0, 0.0, self.omega)
        odom = self.odom_msg
        odom.header.stamp = stamp
        odom.pose.pose.position.x = self.x
        odom.pose.pose.position.y = self.y
        odom.pose.pose.orientation.z = qz
        odom.pose.pose.orientation.w = qw
        odom.twist.twist.linear.x = self.v
        odom.twist.twist.angular.z = self.omega
        return odom

    def _transform(self, stamp: Any, ns: int, qz: float, qw: float) -> Any:
        if self.serialized:
            return self.tf_writer.encode(ns, self.x, self.y, 0.0, 0.0, 0.0, qz, qw)
        tf = self.tf_msg.transforms[0]
        tf.header.stamp = stamp
        tf.transform.translation.x = self.x
        tf.transform.translation.y = self.y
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

    def _on_timer(self) -> None:
        """realtime: integrate the held command over the time that really passed since the
        last tick (the exact step (34) with that dt, at most MAX_REALTIME_STEP tau), so late
        timer ticks slow nothing down; then publish the state stamped now."""
        now = self.get_clock().now()
        if self.started and self.last_tick is not None:
            dt = (now - self.last_tick).nanoseconds / NS_PER_S
            self.step_seconds = min(max(dt, 0.0), MAX_REALTIME_STEP * self.tau)
        self.last_tick = now
        if self.started:
            fresh = (self.command_time is not None
                     and (now - self.command_time).nanoseconds <= self.cmd_timeout * NS_PER_S)
            if not fresh and self.command_time is not None:
                self.warn.start('timeout', f'{self.name}: no cmd_vel for more than '
                                f'{self.cmd_timeout} s, stopping')
            elif fresh:
                self.warn.clear('timeout', f'{self.name}: cmd_vel again',
                                self.get_logger().info)
            self._integrate(*(self.command if fresh else (0.0, 0.0)))
        self.started = True
        self._publish(now.to_msg())
        self.step_seconds = self.tau

    def _on_clock(self, data: bytes) -> None:
        """A /clock tick as CDR bytes (only its time is read, see nodes.cdr)."""
        stamp = header_stamp(data)
        if stamp < 0:
            return
        tick = ns_to_step(stamp, self.tau_ns)
        if tick < self.tick:
            return
        if tick > max(self.tick, self.step) + 1:
            # the lockstep clock advances one step at a time: a leap is not its tick
            self.warn.start('bad_clock', f'{self.name}: refused a /clock tick at step {tick} '
                            f'(this robot is at step {self.step}): not from the lockstep clock')
            return
        self.tick = tick
        if tick == self.step:
            self._publish(time_msg(self.step * self.tau_ns))   # (re)publish odom(t_step)
        self._lockstep_advance()

    def _lockstep_advance(self) -> None:
        """Step while the clock is ahead and the command of the current step is here."""
        while self.tick > self.step and self.step in self.pending:
            self._integrate(*self.pending.pop(self.step))
            self.step += 1
            self._publish(time_msg(self.step * self.tau_ns))


def main(args: Optional[List[str]] = None) -> None:
    run(RobotSim, args)


if __name__ == '__main__':
    main()
