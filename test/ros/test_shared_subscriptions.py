"""The nodes of one process take /clock and the leader pose through one subscription each
(formation_control.nodes.one_process.shared_subscriptions), and the graph check that holds t = 0
back still sees every follower served, but not a follower of another process."""
import pytest
import rclpy
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock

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
