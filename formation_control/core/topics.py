"""The formation's graph contract: every topic and frame name the package publishes or listens
to, with its message type. Pure (no rclpy): the nodes, the recorder, the bag reader, the
analysis and the run scripts all take the names from here; QoS stays with the nodes.

Per follower ``NAME`` (its namespace ``/NAME``): ``/NAME/odom`` (nav_msgs/Odometry, from its
robot_sim), ``/NAME/cmd_vel`` (geometry_msgs/TwistStamped, from its follower_controller),
``/NAME/joint_states`` and ``/NAME/wheel_commands`` (sensor_msgs/JointState: the wheel speeds
applied and asked), ``/NAME/path`` (nav_msgs/Path) and ``/NAME/formation_error``
(std_msgs/Float64MultiArray, from the checker).
"""
from __future__ import annotations

from typing import Dict, List, Sequence

#: The leader's pose as the followers take it (geometry_msgs/PoseStamped).
LEADER_POSE_TOPIC = '/formation/leader_pose'
#: The leader's namespace: its odometry and command as a robot's.
LEADER_NAMESPACE = '/formation/leader'
LEADER_ODOM_TOPIC = LEADER_NAMESPACE + '/odom'
LEADER_CMD_TOPIC = LEADER_NAMESPACE + '/cmd_vel'
#: x_d(t) over one lap (nav_msgs/Path, latched).
REFERENCE_PATH_TOPIC = '/formation/reference_path'
#: Goals for the virtual leader: one pose, or a path of them.
GOAL_POSE_TOPIC = '/formation/goal_pose'
GOAL_PATH_TOPIC = '/formation/goal_path'
#: The checker's and the leader's markers (visualization_msgs/MarkerArray).
MARKERS_TOPIC = '/formation/markers'
DIAGNOSTICS_TOPIC = '/diagnostics'
CLOCK_TOPIC = '/clock'
TF_TOPIC = '/tf'
TF_STATIC_TOPIC = '/tf_static'
#: The fixed frame every pose is given in by default.
WORLD_FRAME = 'world'

#: The topics of each follower (and of the leader: odom, cmd_vel), relative to its namespace.
FOLLOWER_TOPICS = ('odom', 'cmd_vel', 'joint_states', 'wheel_commands', 'path',
                   'formation_error')

#: The message type of every topic, by name or by a follower topic's last part.
TOPIC_TYPES: Dict[str, str] = {
    LEADER_POSE_TOPIC: 'geometry_msgs/msg/PoseStamped',
    REFERENCE_PATH_TOPIC: 'nav_msgs/msg/Path',
    GOAL_POSE_TOPIC: 'geometry_msgs/msg/PoseStamped',
    GOAL_PATH_TOPIC: 'nav_msgs/msg/Path',
    MARKERS_TOPIC: 'visualization_msgs/msg/MarkerArray',
    DIAGNOSTICS_TOPIC: 'diagnostic_msgs/msg/DiagnosticArray',
    CLOCK_TOPIC: 'rosgraph_msgs/msg/Clock',
    TF_TOPIC: 'tf2_msgs/msg/TFMessage',
    TF_STATIC_TOPIC: 'tf2_msgs/msg/TFMessage',
    'odom': 'nav_msgs/msg/Odometry',
    'cmd_vel': 'geometry_msgs/msg/TwistStamped',
    'joint_states': 'sensor_msgs/msg/JointState',
    'wheel_commands': 'sensor_msgs/msg/JointState',
    'path': 'nav_msgs/msg/Path',
    'formation_error': 'std_msgs/msg/Float64MultiArray',
}


def robot_topic(robot: str, kind: str) -> str:
    """``/ROBOT/KIND`` of a follower, ``/formation/leader/KIND`` of the leader (``robot``
    'leader')."""
    return f'{LEADER_NAMESPACE}/{kind}' if robot == 'leader' else f'/{robot}/{kind}'


def formation_topics(followers: Sequence[str]) -> List[str]:
    """Every topic the formation of ``followers`` publishes (what the recorder records by
    default): the leader's, the goals sent to it, the markers, each follower's odom, cmd_vel,
    joint_states, wheel_commands, path and formation_error, /diagnostics, /clock, /tf and
    /tf_static."""
    return ([LEADER_POSE_TOPIC, LEADER_ODOM_TOPIC, LEADER_CMD_TOPIC, REFERENCE_PATH_TOPIC,
             GOAL_POSE_TOPIC, GOAL_PATH_TOPIC, MARKERS_TOPIC, DIAGNOSTICS_TOPIC, CLOCK_TOPIC,
             TF_TOPIC, TF_STATIC_TOPIC]
            + [f'/{f}/{t}' for f in followers for t in FOLLOWER_TOPICS])
