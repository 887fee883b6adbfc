"""The nodes of one process take /clock and the leader pose through one subscription each
(formation_control.nodes.one_process.shared_subscriptions), and the graph check that holds t = 0
back still sees every follower served, but not a follower of another process."""
import pytest
import rclpy
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock

from formation_control.bag.reader import read_raw
from formation_control.core.topics import LEADER_POSE_TOPIC
from formation_control.nodes.follower.follower_controller import FollowerController
from formation_control.nodes.one_process.shared_subscriptions import (share_leader_pose,
                                                                      share_time_source)
from formation_control.nodes.plumbing.cdr_writers import PoseStampedWriter
from formation_control.nodes.plumbing.graph import missing_subscriptions
from formation_control.nodes.plumbing.qos import STATE_QOS
from ros_helpers import destroy, overrides, spin_until

pytestmark = pytest.mark.untimed   # no wall-clock rate is judged: may share the machine


def test_one_time_source_drives_every_clock_of_a_process(ctx):
    """share_time_source: one /clock subscription in the process, every node's clock still
    follows /clock."""
    sim = [Parameter('use_sim_time', value=True)]
    nodes = [Node(f'n{i}', context=ctx, parameter_overrides=sim) for i in range(3)]
    pub_node = rclpy.create_node('clock_pub', context=ctx)
    pub = pub_node.create_publisher(Clock, '/clock', 10)
    assert share_time_source(nodes) == 2
    executor = SingleThreadedExecutor(context=ctx)
    for node in nodes + [pub_node]:
        executor.add_node(node)

    def at(sec):
        pub.publish(Clock(clock=Time(sec=sec)))
        return all(n.get_clock().now().nanoseconds == sec * 10**9 for n in nodes)
    assert spin_until(executor, lambda: at(42), 10.0)
    assert spin_until(executor, lambda: pub_node.count_subscribers('/clock') == 1, 5.0)
    destroy(executor, nodes + [pub_node])


def _follower(ctx, config, name):
    node = FollowerController(context=ctx, namespace=name, parameter_overrides=overrides(
        config, time_mode='realtime', robot_name=name))
    node.schedule.predictor.timeout = 60.0     # a busy machine must not make the leader silent
    return node


def _leader_subscribers(node):
    return sorted(f'{i.node_namespace}/{i.node_name}'
                  for i in node.get_subscriptions_info_by_topic(LEADER_POSE_TOPIC))


def test_the_followers_of_a_process_take_the_leader_pose_through_one_subscription(ctx, config):
    """Three followers of one process: one subscription on the graph, each follower takes
    every pose, and the graph check counts all three served. A follower of another process
    whose own subscription is gone is not served by it: the check still waits for it."""
    here = [_follower(ctx, config, name) for name in ('robot1', 'robot2', 'robot3')]
    assert share_leader_pose(here) == 2
    assert share_leader_pose(here[:1]) == 0
    apart = Context()               # another process: another DDS participant, the same domain
    rclpy.init(context=apart, domain_id=ctx.get_domain_id())
    away = _follower(apart, config, 'robot4')
    away.destroy_subscription(away.leader_subscription)
    leader = rclpy.create_node('virtual_leader', context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    try:
        publisher = leader.create_publisher(PoseStamped, LEADER_POSE_TOPIC, STATE_QOS)
        for node in here + [leader]:
            executor.add_node(node)
        writer = PoseStampedWriter('world')

        def taken():
            stamp = leader.get_clock().now().nanoseconds
            publisher.publish(writer.encode(stamp, 1.5, -0.5, 0.0, 0.0, 0.0, 0.0, 1.0))
            return all(f.leader is not None for f in here)
        assert spin_until(executor, taken, 20.0)
        assert all(f.leader[:2] == (1.5, -0.5) for f in here)

        def waiting_for():
            return [m.split(' <- ')[0] for m in missing_subscriptions(
                leader, ['robot1', 'robot2', 'robot3', 'robot4'], [])
                if m.endswith(LEADER_POSE_TOPIC)]
        # robot4's controller on its odometry is on the graph, but not on the leader pose
        assert spin_until(executor, lambda: waiting_for() == ['/robot4/follower_controller']
                          and _leader_subscribers(leader) == ['/robot1/follower_controller']
                          and leader.count_subscribers('/robot4/odom') == 1, 20.0), (
            waiting_for(), _leader_subscribers(leader))
    finally:
        destroy(executor, here + [leader])
        away.destroy_node()
        rclpy.shutdown(context=apart)


def _odometry(k):
    msg = Odometry()
    msg.header.stamp.sec, msg.header.frame_id = 100 + k, 'robot1/odom'
    msg.child_frame_id = 'robot1/base_link'
    msg.pose.pose.position.x, msg.pose.pose.orientation.w = 0.01 * k, 1.0
    return msg


def test_a_recorder_beside_the_checker_writes_what_the_checker_hears(ctx, config, tmp_path):
    """A recorder built with the checker's tap has no subscription of its own on the robots'
    state topics, writes every message the checker hears on them, once, and the graph check
    counts it as recording them; a recorder of another process does not count through it. A
    tapped topic's first message heard before its publisher was discovered is written too."""
    from formation_control.core.time_mode import time_mode
    from formation_control.nodes.checker.checker import Checker
    from formation_control.nodes.one_process.shared_subscriptions import recorder_tap
    from formation_control.nodes.plumbing.qos import qos_monitoring, with_monitoring
    from formation_control.nodes.recording.recorder import Recorder
    checker = Checker(context=ctx, parameter_overrides=overrides(config, time_mode='realtime'))
    recorder = Recorder(tap=recorder_tap(checker), context=ctx, parameter_overrides=overrides(
        config, time_mode='realtime', output=str(tmp_path / 'bag')))
    assert {'/robot1/odom', '/robot1/cmd_vel', '/formation/leader/odom'} <= set(recorder.tapped)
    assert '/formation/leader_pose' not in recorder.tapped         # the checker does not take it
    recorder._on_message('/robot5/odom', serialize_message(_odometry(0)))   # before discovery
    apart = Context()
    rclpy.init(context=apart, domain_id=ctx.get_domain_id())
    stranger = rclpy.create_node('recorder2', context=apart)      # another process's recorder
    robot = rclpy.create_node('robot_sim', namespace='robot1', context=ctx)
    offered = with_monitoring(STATE_QOS, *qos_monitoring(-1, -1, time_mode('realtime')))
    odom = robot.create_publisher(Odometry, '/robot1/odom', offered)
    executor = SingleThreadedExecutor(context=ctx)
    try:
        for node in (checker, recorder, robot):
            executor.add_node(node)
        assert spin_until(executor, lambda: robot.count_subscribers('/robot1/odom') >= 1, 10.0)
        for k in range(1, 21):
            odom.publish(_odometry(k))
        assert spin_until(executor, lambda: recorder.received.get('/robot1/odom') == 20, 20.0)

        def missing():
            listeners = ['checker', 'recorder', 'recorder2']
            return [m for m in missing_subscriptions(robot, ['robot1'], listeners)
                    if m.startswith('recorder') and m.endswith(' <- /robot1/odom')]
        assert spin_until(executor, lambda: missing() == ['recorder2 <- /robot1/odom'], 10.0), (
            missing())
        own = [i for i in robot.get_subscriptions_info_by_topic('/robot1/odom')
               if i.node_name == 'recorder']
        assert own == []
        assert recorder.finish() == 0
    finally:
        destroy(executor, (checker, recorder, robot))
        stranger.destroy_node()
        rclpy.shutdown(context=apart)
    messages = read_raw(tmp_path / 'bag').messages
    got = [deserialize_message(bytes(m.data), Odometry) for m in messages
           if m.topic == '/robot1/odom']
    assert [(m.header.stamp.sec, m.pose.pose.position.x) for m in got] == [
        (100 + k, 0.01 * k) for k in range(1, 21)]
    assert [m.topic for m in messages].count('/robot5/odom') == 1
