"""Collision avoidance in the nodes: a lockstep run with the filter equals the offline simulator; a
neighbour's garbage odometry is refused, a neighbour in its own odom frame is seen where it is."""
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from formation_control.core.simulation.simulator import simulate

from conftest import CONFIG

CROSSING = CONFIG / 'crossing_safety.yaml'


@pytest.mark.untimed
def test_lockstep_run_with_the_filter_equals_the_offline_simulator(ctx):
    """Six follower_controllers, each on its neighbours' odometry, step for step as simulate."""
    from test_nodes_lockstep import run_lockstep, worst_pose_error
    duration = 3.0
    scenario, poses, summary = run_lockstep(ctx, CROSSING, duration)
    offline = simulate(scenario, duration=duration)
    steps = int(round(duration / scenario.controller.sample_time))
    worst = worst_pose_error(poses, offline, steps)
    print(f'worst pose error with the filter over {steps + 1} steps: {worst:.3g}')
    assert worst < 1e-9, worst
    # the checker saw the same closest approach as the offline simulator
    live, ref = summary['separation'], offline.separation().to_dict()
    assert live['closest_pair'] == ref['closest_pair']
    assert_allclose(live['minimum'], ref['minimum'], atol=1e-9)
    assert live['contact_episodes'] == 0 and summary['safety_enabled']


def test_garbage_on_a_neighbours_odometry_is_refused_not_avoided(ctx):
    """A foreign node floods /robot4/odom (NaN, absurd values, random stamps) while robot4's
    robot_sim publishes: robot3's controller keeps running, refuses and counts the garbage,
    and keeps filtering against robot4's real pose."""
    import random
    import rclpy
    from nav_msgs.msg import Odometry
    from rclpy.executors import SingleThreadedExecutor
    from formation_control.nodes.follower.follower_controller import FollowerController
    from formation_control.nodes.robot_sim.robot_sim import RobotSim
    from ros_helpers import destroy, overrides, spin_for
    from test_nodes_hardening import _garbage_odom
    params = overrides(CROSSING, time_mode='realtime', qos_deadline=0.0,
                       qos_liveliness_lease=0.0)
    ctrl = FollowerController(context=ctx, namespace='/robot3', parameter_overrides=params)
    sim = RobotSim(context=ctx, namespace='/robot4', parameter_overrides=params)
    intruder = rclpy.create_node('intruder', context=ctx)
    pub = intruder.create_publisher(Odometry, '/robot4/odom', 50)
    rng = random.Random(3)

    intruder.create_timer(0.002, lambda: pub.publish(_garbage_odom(rng)))
    executor = SingleThreadedExecutor(context=ctx)
    for node in (ctrl, sim, intruder):
        executor.add_node(node)
    try:
        spin_for(executor, 2.0)
        assert ctrl.refused['neighbours'] > 100
        rows, count = ctrl.neighbours.newest(sim.get_clock().now().nanoseconds)
        assert count == 1                  # robot4's real pose, the only neighbour publishing
        assert np.isfinite(rows[0]).all()
        assert_allclose(rows[0, :2], (sim.x, sim.y), atol=0.05)
    finally:
        destroy(executor, (ctrl, sim, intruder))


def test_a_neighbour_in_its_own_odom_frame_is_seen_where_it_is(ctx):
    """robot4 is a robot the formation did not start: its odometry is in its own odom frame,
    whose origin its controller announces on /tf_static (odom_origin). robot3's filter sees it
    in the world frame, not at its odometry's numbers."""
    import rclpy
    from geometry_msgs.msg import TransformStamped
    from nav_msgs.msg import Odometry
    from rclpy.executors import SingleThreadedExecutor
    from tf2_msgs.msg import TFMessage
    from formation_control.nodes.follower.follower_controller import FollowerController
    from formation_control.nodes.plumbing.visuals import TF_STATIC_QOS
    from ros_helpers import destroy, overrides, spin_until
    params = overrides(CROSSING, time_mode='realtime', qos_deadline=0.0,
                       qos_liveliness_lease=0.0)
    ctrl = FollowerController(context=ctx, namespace='/robot3', parameter_overrides=params)
    other = rclpy.create_node('robot4_driver', context=ctx)
    tf_pub = other.create_publisher(TFMessage, '/tf_static', TF_STATIC_QOS)
    odom_pub = other.create_publisher(Odometry, '/robot4/odom', 10)
    origin = TransformStamped()
    origin.header.frame_id, origin.child_frame_id = 'world', 'robot4/odom'
    origin.transform.translation.x, origin.transform.translation.y = 10.0, 1.0
    origin.transform.rotation.z = math.sin(math.pi / 4)       # yaw pi / 2
    origin.transform.rotation.w = math.cos(math.pi / 4)
    tf_pub.publish(TFMessage(transforms=[origin]))
    executor = SingleThreadedExecutor(context=ctx)
    for node in (ctrl, other):
        executor.add_node(node)

    def seen():
        odom = Odometry()
        odom.header.frame_id = 'robot4/odom'
        odom.header.stamp = ctrl.get_clock().now().to_msg()
        odom.pose.pose.position.x = 0.5                        # 0.5 m ahead in its odom frame
        odom.pose.pose.orientation.w = 1.0
        odom_pub.publish(odom)
        executor.spin_once(timeout_sec=0.05)
        rows, count = ctrl.neighbours.newest(ctrl.get_clock().now().nanoseconds)
        return count == 1 and abs(rows[0, 1] - 1.5) < 1e-9
    try:
        assert spin_until(executor, seen, 5.0)
        rows, _ = ctrl.neighbours.newest(ctrl.get_clock().now().nanoseconds)
        assert_allclose(rows[0, :3], (10.0, 1.5, math.pi / 2), atol=1e-9)
    finally:
        destroy(executor, (ctrl, other))
