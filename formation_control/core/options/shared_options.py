"""The node options several nodes share (each node's own table names them), and the options
of a node's process. Pure: no ROS import."""
from __future__ import annotations

from dataclasses import dataclass

from formation_control.core.config.schema import Option, option_field, table_of
from formation_control.core.time_mode import TIME_MODES

TIME_MODE = Option(
    'time_mode', 'string', 'realtime',
    'realtime: wall clock, timers at 1/tau; lockstep: /clock advanced by lockstep_clock when '
    'every robot reported (sets use_sim_time)', choices=tuple(TIME_MODES))
RATE_LIMIT = Option(
    'theta_d_rate_limit', 'string', 'auto',
    'clip |theta_d_hat| of (7) to Omega_max before (12), so |omega_cmd| <= w_max '
    'by construction; overrides the config\'s controller.theta_d_rate_limit; auto: as the '
    "config says, and where it says auto too, on in realtime, off in lockstep (the paper's "
    'controller exactly)',
    choices=('auto', 'on', 'off'))
SERIALIZED_PUBLISH = Option(
    'serialized_publish', 'bool', True,
    'publish the per-step messages (odometry, TF, joint states, commands, the leader pose) as '
    'CDR bytes packed by the package (3-5x cheaper a message); false: rclpy message objects, '
    'the same content')
QOS_DEADLINE = Option(
    'qos_deadline', 'double', -1.0,
    'state topics: DDS deadline offered by publishers and requested by the checker (-1: '
    '0.5 s in realtime, none in lockstep; 0: none, needed for a checker watching publishers '
    'that offer none)', unit='s', minimum=-1.0, maximum=3600.0)
QOS_LIVELINESS_LEASE = Option(
    'qos_liveliness_lease', 'double', -1.0,
    'state topics: DDS automatic liveliness lease (-1: 1 s in realtime, none in lockstep; 0: '
    'none)', unit='s', minimum=-1.0, maximum=3600.0)
ROBOT_NAME = Option(
    'robot_name', 'string', '', 'follower name in formation.followers',
    shown_default='the namespace')
CMD_VEL_STAMPED = Option(
    'cmd_vel_stamped', 'bool', True,
    'cmd_vel is geometry_msgs/TwistStamped (false: Twist; the other type on the topic gives '
    'one warning; lockstep needs stamped commands)')
WAIT_FOR_NODES = Option(
    'wait_for_nodes', 'string_array', [],
    'nodes (e.g. checker, recorder) that must subscribe to every robot state topic before '
    't = 0 (a recorder also to the leader pose, the wheel topics, the reference path and the '
    "checker's outputs)")
WORLD_FRAME = Option(
    'world_frame', 'string', 'world',
    "the formation's fixed frame: the leader's pose, odometry and TF are in it, the followers' "
    "poses are taken in it, the checker's markers drawn in it (map on localised robots)",
    required='must name a frame (e.g. world, map)')
POSE_SOURCE = Option(
    'pose_source', 'string', 'odom',
    "odom: a robot's pose is its odometry's (a follower's odom frame placed at odom_origin); "
    'tf: the pose of its base_frame in world_frame from /tf and /tf_static at the odometry '
    'stamp, through any chain (a localisation: map -> odom -> base_footprint)',
    choices=('odom', 'tf'))
BASE_FRAME = Option(
    'base_frame', 'string', '{robot}/base_link',
    "pose_source tf: a robot's body frame; {robot} stands for the robot's name, and a frame "
    "without it is the robot's own, the same under each other robot's prefix for the others "
    '(tb1/base_footprint -> tb2/base_footprint)', required='must name a frame')
TRANSFORM_TIMEOUT = Option(
    'transform_timeout', 'double', 0.5,
    'pose_source tf (leader_relay: source_frame): a transform of the chain further than this '
    "from the stamp looked up (the odometry's) is stale: the pose is refused", unit='s',
    minimum=0.0, maximum=60.0)
EXECUTOR = Option(
    'executor', 'string', 'events',
    "rclpy executor of the node's process: events (rclpy's C++ events executor, several "
    "times less CPU per callback), single (rclpy's single-threaded executor), multi (a thread "
    'pool)', choices=('events', 'single', 'multi'))


@dataclass(frozen=True)
class ProcessOptions:
    """Options of a node's process rather than of one node (declared by the process's main())."""

    executor: str = option_field(EXECUTOR)


#: The process's table.
PROCESS = table_of(ProcessOptions)
