"""Driving the formation by goals, in-process on private contexts: a goal list in lockstep
equals the offline simulator; goals sent live replan from the reference's state (no jump in
x_d), are recorded as reference paths, and bad ones are refused with one line each."""
from __future__ import annotations

import math

import pytest
import rclpy
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from rclpy.executors import SingleThreadedExecutor

from formation_control.core.simulation.simulator import simulate
from test_nodes_lockstep import build, run_lockstep, worst_pose_error
from ros_helpers import destroy, spin_until

GOALS_CONFIG = '''/**:
  ros__parameters:
    robot: {wheel_radius: 0.02, wheel_base: 0.09, max_wheel_speed: 52.0,
            max_linear_speed: 0.52, max_angular_speed: 11.5}
    controller: {eta_v: 10.0, eta_omega: 10.0, sample_time: 0.01, epsilon: 0.1,
                 omega_margin: 7.9}
    trajectory: {type: goals, speed: 0.3%s}
    leader: {initial_pose: [0.0, 0.0, 0.0]}
    formation: {radius: 0.5, angles: [2.0943951023931953, -2.0943951023931953],
                followers: [alpha, beta]}
'''


def _config(tmp_path, goals=None):
    path = tmp_path / 'goals.yaml'
    path.write_text(GOALS_CONFIG % ('' if goals is None else f', goals: {goals}'))
    return path


@pytest.mark.untimed
def test_a_goal_list_in_lockstep_equals_the_offline_simulator(ctx, tmp_path):
    config = _config(tmp_path, '[3.0, 1.0, 5.0, 3.0]')
    scenario, poses, summary = run_lockstep(ctx, config, 3.0)
    offline = simulate(scenario, duration=3.0)
    worst = worst_pose_error(poses, offline, 300)
    print(f'goals: worst pose error over 301 steps x 3 robots: {worst:.3g}')
    assert worst < 1e-9, worst
    assert summary['violating_robots'] == []


def _pose(x, y, frame='world', stamp_ns=0):
    msg = PoseStamped()
    msg.header.frame_id = frame
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    msg.pose.position.x, msg.pose.position.y = x, y
    msg.pose.orientation.w = 1.0
    return msg


def test_live_goals_replan_without_a_jump_and_bad_ones_are_refused(ctx, tmp_path):
    """Lockstep, no goal in the config: the leader holds; a goal stamped 1 s is taken at
    step 100 exactly; a Path replaces it at 4 s; a goal in another frame, a NaN, one beyond
    goal_range and one the formation cannot follow (too tight a turn) are each refused with a
    line and the plan in force stays; every plan is on /formation/reference_path."""
    config = _config(tmp_path)
    scenario, nodes = build(ctx, config, 5.0)
    leader = nodes[0]
    probe = rclpy.create_node('rviz', context=ctx)
    goal_pub = probe.create_publisher(PoseStamped, '/formation/goal_pose', 10)
    path_pub = probe.create_publisher(Path, '/formation/goal_path', 10)
    paths, xd = [], {}
    probe.create_subscription(Path, '/formation/reference_path', paths.append,
                              rclpy.qos.QoSProfile(
                                  depth=10, durability=rclpy.qos.DurabilityPolicy.TRANSIENT_LOCAL))
    executor = SingleThreadedExecutor(context=ctx)
    for node in nodes + [probe]:
        executor.add_node(node)
    clock = nodes[2]
    sent = set()

    def script():
        step = leader.step
        xd[step] = tuple(float(v) for v in leader.trajectory.position(step * leader.tau))
        if step >= 20 and 'first' not in sent:
            sent.add('first')
            goal_pub.publish(_pose(3.0, 1.0, stamp_ns=1_000_000_000))
            for bad in (_pose(1.0, 1.0, frame='map'), _pose(math.nan, 1.0),
                        _pose(500.0, 0.0)):
                goal_pub.publish(bad)
        if step >= 250 and 'tight' not in sent:
            sent.add('tight')
            goal_pub.publish(_pose(leader.state.x + 0.1, leader.state.y + 0.6))
        if step >= 300 and 'path' not in sent:
            sent.add('path')
            path = Path()
            path.header.frame_id = 'world'
            path.header.stamp.sec = 4
            for x, y in ((5.0, 2.0), (7.0, 4.0)):
                pose = _pose(x, y, frame='')
                path.poses.append(pose)
            path_pub.publish(path)
        return clock.done
    try:
        assert spin_until(executor, script, timeout=120.0), f'stalled at {clock.step}'
        spin_until(executor, lambda: False, timeout=0.3)
    finally:
        live = leader.live
        pieces = [(start, plan) for start, plan in leader.trajectory.pieces]
        destroy(executor, nodes + [probe])
    # the first goal waited for its stamp: the step at 1 s
    assert [start for start, _ in pieces] == [0.0, 1.0, 4.0]
    assert live.accepted == 2 and live.refused == 4
    # x_d never jumps: a step of it is at most the planned speed (0.3 m/s) times tau
    steps = sorted(xd)
    jumps = [math.dist(xd[a], xd[b]) for a, b in zip(steps, steps[1:]) if b == a + 1]
    assert max(jumps) <= 1.001 * 0.3 * 0.01
    # the config's plan (holding) and the two new ones: each stamped with the leader's t = 0,
    # its poses with when x_d is there
    assert [p.header.stamp.sec + p.header.stamp.nanosec for p in paths] == [0, 0, 0]
    starts = [p.poses[0].header.stamp.sec + p.poses[0].header.stamp.nanosec * 1e-9
              for p in paths]
    assert starts == [0.0, 1.0, 4.0], starts
    last = paths[-1].poses[-1].pose.position
    assert math.hypot(last.x - 7.0, last.y - 4.0) < 1e-9
    # the leader on its way, on x_d (the realtime test follows a goal to its end)
    assert math.dist(xd[max(steps)], (leader.state.x, leader.state.y)) < 0.3


@pytest.mark.untimed
def test_goals_for_a_fixed_reference_are_refused(ctx, root):
    """An ellipse is not replanned: the goal is refused with one line."""
    config = root / 'config/example1_single.yaml'
    _, nodes = build(ctx, config, 1.0)
    probe = rclpy.create_node('rviz', context=ctx)
    goal_pub = probe.create_publisher(PoseStamped, '/formation/goal_pose', 10)
    executor = SingleThreadedExecutor(context=ctx)
    for node in nodes + [probe]:
        executor.add_node(node)
    try:
        spin_until(executor, lambda: goal_pub.get_subscription_count() > 0, 10.0)
        goal_pub.publish(_pose(1.0, 1.0))
        assert spin_until(executor, lambda: nodes[2].done, timeout=60.0)
        assert nodes[0].live.refused == 1
    finally:
        destroy(executor, nodes + [probe])


@pytest.mark.untimed
def test_goal_range_is_an_option(ctx, tmp_path):
    _, nodes = build(ctx, _config(tmp_path), 0.1, goal_range=2.0)
    try:
        assert nodes[0].live.goal_range == 2.0
        assert nodes[0].get_parameter('goal_range').value == 2.0
    finally:
        for node in nodes:
            node.destroy_node()


def test_a_realtime_formation_goes_to_a_goal_clicked_while_it_runs(ctx, tmp_path):
    """Realtime, no goal in the config: one PoseStamped goal in world on /formation/goal_pose
    after 1 s; the leader ends within 0.3 m of it, no follower exceeds w_max, the bag holds the
    reference path twice and analyze aligns the leader with the recorded plans."""
    import time
    from formation_control.bag.reader import read_bag
    from formation_control.nodes.checker.checker import Checker
    from formation_control.nodes.follower.follower_controller import FollowerController
    from formation_control.nodes.leader.virtual_leader import VirtualLeader
    from formation_control.nodes.recording.recorder import Recorder
    from formation_control.nodes.robot_sim.robot_sim import RobotSim
    from bag_helpers import run_in_process
    from ros_helpers import overrides
    config = _config(tmp_path)
    params = overrides(config, time_mode='realtime')
    nodes = [Recorder(context=ctx, parameter_overrides=overrides(
        config, output=str(tmp_path / 'bag'))), Checker(context=ctx, parameter_overrides=params)]
    for name in ('alpha', 'beta'):
        nodes += [RobotSim(context=ctx, namespace=f'/{name}', parameter_overrides=params),
                  FollowerController(context=ctx, namespace=f'/{name}',
                                     parameter_overrides=params)]
    leader = VirtualLeader(context=ctx, parameter_overrides=params)
    probe = rclpy.create_node('rviz', context=ctx)
    goal_pub = probe.create_publisher(PoseStamped, '/formation/goal_pose', 10)
    executor = SingleThreadedExecutor(context=ctx)
    for node in nodes + [leader, probe]:
        executor.add_node(node)
    goal = (1.0, 0.2)
    try:
        spin_until(executor, lambda: False, 1.0)
        goal_pub.publish(_pose(*goal, stamp_ns=time.time_ns()))
        # until x_d has come to rest at the goal (the plan's end) and the leader is there
        arrived = spin_until(executor, lambda: leader.live.accepted == 1 and (
            leader.step * leader.tau > leader.trajectory.period) and math.hypot(
                leader.state.x - goal[0], leader.state.y - goal[1]) < 0.3, 40.0)
        spin_until(executor, lambda: False, 1.0)
        summary = nodes[1].summary()
        assert nodes[0].finish() == 0
    finally:
        destroy(executor, nodes + [leader, probe])
    assert arrived, (leader.state.x, leader.state.y)
    assert summary['violating_robots'] == []
    bag = read_bag(tmp_path / 'bag')
    assert bag.topics['/formation/reference_path'].count >= 2
    assert bag.topics['/formation/goal_pose'].count == 1
    assert len(bag.reference_plans) == 2
    result = run_in_process('analyze', tmp_path / 'bag', '--config', config, '--out',
                            tmp_path / 'report', '--no-plots')
    assert result.returncode == 0, result.stderr
    assert '1 plan(s) made from goals received live' in result.stderr
    import json
    leader_d = json.loads((tmp_path / 'report/summary.json').read_text())['robots']['leader']
    assert leader_d['final_D'] < 0.05, leader_d['final_D']
