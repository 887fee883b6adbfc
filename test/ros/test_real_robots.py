"""Real robots in a real TF tree, in-process on a private context: a leader that is a robot
(leader_relay), a follower the formation did not start whose odometry drifts and that a
localisation corrects (pose_source tf), a chain that goes stale, a leader leaving its
envelope (the checker reports it).

The stand-in robots are written here apart from the package: a follower whose wheels read 8 %
fast and turn 6 % slow (its odometry drifts), its /tf ``tb1/odom -> tb1/base_footprint`` from
that odometry, and a localisation publishing ``map -> tb1/odom`` at 10 Hz that makes the chain
the truth. Time is the stamps' own: each step waits for the follower's answer, so 30 s of run
take a few seconds of wall time.
"""
from __future__ import annotations

import json
import math

import pytest

import rclpy
from geometry_msgs.msg import TransformStamped, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.executors import SingleThreadedExecutor
from tf2_msgs.msg import TFMessage

from formation_control.core.config.parser import load_scenario
from formation_control.core.control.kinematics import clamp_wheels, unicycle_step
from formation_control.core.control.slots import slot_goal
from formation_control.nodes.checker.checker import Checker
from formation_control.nodes.follower.follower_controller import FollowerController
from formation_control.nodes.leader.leader_relay import LeaderRelay
from formation_control.nodes.recording.recorder import Recorder
from bag_helpers import run_in_process
from ros_helpers import destroy, overrides, spin_until
from messages import odometry, stamp

S = 1_000_000_000
T0 = 1000 * S                     # the stamps start at 1000 s (a robot's clock, not zero)
SPEED_READ, TURN_APPLIED = 1.08, 0.94


def _quaternion(yaw):
    return math.sin(yaw / 2), math.cos(yaw / 2)


def _compose(a, b):
    """Planar a -> b then b -> c."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], a[2] + b[2]


def _inverse(a):
    c, s = math.cos(a[2]), math.sin(a[2])
    return -c * a[0] - s * a[1], s * a[0] - c * a[1], -a[2]


def _transform(parent, child, ns, pose):
    tf = TransformStamped()
    stamp(tf.header, ns)
    tf.header.frame_id, tf.child_frame_id = parent, child
    tf.transform.translation.x, tf.transform.translation.y = pose[0], pose[1]
    tf.transform.rotation.z, tf.transform.rotation.w = _quaternion(pose[2])
    return tf


def _odometry(frame, child, ns, pose, v=0.0, omega=0.0):
    return odometry(ns, pose[0], pose[1], pose[2], frame=frame, child=child, v=v, omega=omega)


def leader_motion(t):
    """(v [m/s], omega [rad/s]) of the stand-in leader robot: straight, a left turn of 2.5 m,
    straight, a right turn of 3 m (within the envelope: 0.08 m/s, turns >= 1.5 m)."""
    v = 0.06
    phase = t % 40.0
    omega = v / 2.5 if 10.0 <= phase < 20.0 else -v / 3.0 if 30.0 <= phase < 40.0 else 0.0
    return v, omega


class StandIns:
    """The world outside the package: the leader robot tb0, the follower robot tb1 with its
    drifting odometry, and a localisation."""

    def __init__(self, ctx, config, localisation=lambda t: True, motion=leader_motion):
        self.scenario = load_scenario(config)
        self.node = rclpy.create_node('stand_ins', context=ctx)
        self.leader_pub = self.node.create_publisher(Odometry, '/tb0/odom', 50)
        self.odom_pub = self.node.create_publisher(Odometry, '/tb1/odom', 50)
        self.tf_pub = self.node.create_publisher(TFMessage, '/tf', 100)
        self.commands = {}
        self.node.create_subscription(TwistStamped, '/tb1/cmd_vel', self._on_cmd, 50)
        self.localisation, self.motion = localisation, motion
        self.tau = self.scenario.controller.sample_time
        self.leader = (0.0, 0.0, 0.0)
        slot = self.scenario.formation.slots[0]
        gx, gy = slot_goal(0.0, 0.0, 0.0, slot.radius, slot.angle)
        self.truth = (gx, gy, 0.0)                      # tb1 in map
        self.odom_origin = self.truth                   # where its odometry started
        self.odom = (0.0, 0.0, 0.0)                     # what its odometry believes
        self.errors = []                                # (t, distance to the slot [m])

    def _on_cmd(self, msg):
        stamp = msg.header.stamp.sec * S + msg.header.stamp.nanosec
        self.commands[stamp] = (msg.twist.linear.x, msg.twist.angular.z)

    def publish(self, k):
        t, ns = k * self.tau, T0 + int(round(k * self.tau * S))
        self.leader_pub.publish(_odometry('tb0/odom', 'tb0/base_footprint', ns, self.leader,
                                          *self.motion(t)))
        transforms = [_transform('tb1/odom', 'tb1/base_footprint', ns, self.odom)]
        if k % 2 == 0 and self.localisation(t):       # 10 Hz
            correction = _compose(self.truth, _inverse(self.odom))
            transforms.append(_transform('map', 'tb1/odom', ns, correction))
        self.tf_pub.publish(TFMessage(transforms=transforms))
        self.odom_pub.publish(_odometry('tb1/odom', 'tb1/base_footprint', ns, self.odom))
        return ns

    def advance(self, k, command):
        """The robots over one step: the leader on its motion, tb1 on its command through its
        wheels (it turns 6 % slow; its odometry reads 8 % fast and believes the turn)."""
        robot, tau = self.scenario.robot, self.tau
        v, omega = self.motion(k * tau)
        self.leader = unicycle_step(*self.leader, v, omega, tau)
        v, omega, _, _, _ = clamp_wheels(*command, robot.wheel_radius, robot.wheel_base,
                                         robot.max_wheel_speed)
        self.truth = unicycle_step(*self.truth, v, TURN_APPLIED * omega, tau)
        self.odom = unicycle_step(*self.odom, SPEED_READ * v, omega, tau)
        slot = self.scenario.formation.slots[0]
        gx, gy = slot_goal(*self.leader, slot.radius, slot.angle)
        self.errors.append(((k + 1) * tau, math.hypot(gx - self.truth[0], gy - self.truth[1])))


def _run(ctx, config, seconds, follower_params, bag=None, **stand_in):
    """Drive tb0 (relayed), tb1 (a follower_controller) and a checker for ``seconds``
    (and a recorder into ``bag``)."""
    world = StandIns(ctx, config, **stand_in)
    common = dict(world_frame='map', qos_deadline=0.0, qos_liveliness_lease=0.0)
    relay = LeaderRelay(context=ctx, parameter_overrides=overrides(
        config, source='/tb0/odom', **common))
    ctrl = FollowerController(context=ctx, namespace='/tb1', parameter_overrides=overrides(
        config, **common, **follower_params))
    placing = {k: v for k, v in follower_params.items() if k in ('pose_source', 'base_frame')}
    checker = Checker(context=ctx, parameter_overrides=overrides(config, **common, **placing))
    executor = SingleThreadedExecutor(context=ctx)
    nodes = (world.node, relay, ctrl, checker)
    if bag is not None:
        nodes += (Recorder(context=ctx, parameter_overrides=overrides(config, output=str(bag))),)
    for node in nodes:
        executor.add_node(node)
    try:
        assert spin_until(executor, lambda: all(
            pub.get_subscription_count() for pub in (world.leader_pub, world.odom_pub)), 10.0)
        for k in range(int(round(seconds / world.tau))):
            ns = world.publish(k)
            assert spin_until(executor, lambda: ns in world.commands, 5.0), f'step {k}'
            world.advance(k, world.commands[ns])
        spin_until(executor, lambda: False, 0.2)
        if bag is not None:
            assert nodes[-1].finish() == 0
        return world, relay, ctrl, checker
    finally:
        checker.commands.settle_all()
        destroy(executor, nodes)


@pytest.fixture
def tb1_config(root, tmp_path):
    """The external-leader config with tb1 alone (what a bag of these runs holds)."""
    config = tmp_path / 'tb1_only.yaml'
    config.write_text((root / 'config/external_leader.yaml').read_text().replace(
        'angles: [2.356194490192345, -2.356194490192345]', 'angles: [2.356194490192345]').replace(
        'followers: [tb1, tb2]', 'followers: [tb1]'))
    return config


def _error_at(world, t):
    return next(d for tk, d in world.errors if tk >= t - 1e-9)


def test_a_drifting_robot_is_held_on_its_slot_through_the_localisation(
        ctx, tb1_config, tmp_path):
    """pose_source tf, base_frame tb1/base_footprint, world_frame map: the drifting robot stays
    within 0.3 m of its slot (and within b_D = 0.3345 m of check_formation) after 30 s; the
    relayed leader never leaves its envelope; the checker, and analyze on the recorded bag,
    place the robot through the same chain."""
    config = tb1_config
    world, relay, ctrl, checker = _run(ctx, config, 60.0, dict(
        pose_source='tf', base_frame='tb1/base_footprint'), bag=tmp_path / 'bag')
    late = [d for t, d in world.errors if t >= 30.0]
    print(f'pose_source tf: distance to the slot after 30 s at most {max(late):.3f} m, at 60 s '
          f'{world.errors[-1][1]:.3f} m; odometry drifted '
          f'{math.dist(_compose(world.odom_origin, world.odom)[:2], world.truth[:2]):.3f} m')
    assert max(late) < 0.3
    assert ctrl.refused['own'] == 0 and relay.refused == 0 and relay.relayed == 1200
    envelope = checker.summary()['leader_envelope']
    assert envelope['episodes'] == [] and 0.055 < envelope['max_seen_speed'] < 0.065
    assert not checker.summary()['violating_robots']
    # the checker places tb1 through the same chain: where it truly is, one step behind
    assert math.dist(checker.robots['tb1'].position, world.truth[:2]) < 0.01
    assert checker.robots['tb1'].unplaced_states == 0
    placed = run_in_process('analyze', tmp_path / 'bag', '--config', config, '--out',
                            tmp_path / 'report', '--no-plots', '--pose-source', 'tf',
                            '--world-frame', 'map', '--base-frame', '{robot}/base_footprint')
    assert placed.returncode == 0, placed.stderr
    final_d = json.loads((tmp_path / 'report/summary.json').read_text())[
        'robots']['tb1']['final_D']
    # the bag's last odometry is one step before the robot's last move
    assert abs(final_d - world.errors[-2][1]) < 0.005, (final_d, world.errors[-2:])


def test_the_same_robot_on_its_odometry_drifts_off_its_slot(ctx, root):
    """The baseline the previous test beats: pose_source odom with odom_origin at its start
    follows the drifting odometry, and is off its slot by more than 0.3 m within 60 s."""
    config = root / 'config/external_leader.yaml'
    slot = load_scenario(config).formation.slots[0]
    gx, gy = slot_goal(0.0, 0.0, 0.0, slot.radius, slot.angle)
    world, _, ctrl, _ = _run(ctx, config, 60.0, dict(odom_origin=[gx, gy, 0.0]))
    print(f'pose_source odom: distance to the slot at 30 s {_error_at(world, 30.0):.3f} m, '
          f'at 60 s {world.errors[-1][1]:.3f} m')
    assert world.errors[-1][1] > 0.3 and ctrl.refused['own'] == 0


def test_a_stale_chain_is_refused_the_robot_stops_and_resumes(ctx, root):
    """The localisation goes quiet from 10 s to 15 s: once its last map -> odom is older than
    transform_timeout (0.5 s) the odometry is refused (counted, one log episode) and the robot
    commanded zero; when it is back the follower resumes and holds its slot again."""
    config = root / 'config/external_leader.yaml'
    world, _, ctrl, checker = _run(ctx, config, 30.0, dict(
        pose_source='tf', base_frame='tb1/base_footprint'),
        localisation=lambda t: not 10.0 <= t < 15.0)
    tau = world.tau
    stamps = sorted(world.commands)
    at = {round((ns - T0) / S / tau): world.commands[ns] for ns in stamps}
    stale = [at[k] for k in range(round(10.6 / tau), round(14.9 / tau))]
    assert all(cmd == (0.0, 0.0) for cmd in stale)
    assert any(cmd != (0.0, 0.0) for cmd in (at[k] for k in range(round(15.1 / tau),
                                                                  round(16.0 / tau))))
    # the last map -> odom at 9.9 s holds until 10.4 s: refused from 10.45 s to 14.95 s
    assert 85 <= ctrl.refused['own'] <= 92
    assert ctrl.log.count('bad_own') == ctrl.refused['own']
    assert ctrl.estimator_restarts >= 1
    assert max(d for t, d in world.errors if t >= 25.0) < 0.3
    assert checker.robots['tb1'].unplaced_states == ctrl.refused['own']
    assert checker.robots['tb1'].violations == []


def test_a_leader_leaving_its_envelope_is_reported(ctx, tb1_config, tmp_path):
    """The relayed leader speeds up to 0.12 m/s (envelope 0.08 m/s) from 4 s to 7 s, then
    turns on a 0.8 m radius (envelope 1.5 m) from 10 s to 13 s: two episodes, each a WARN
    line, in the checker's summary and its diagnostics, and in the report of the bag."""
    config = tb1_config

    def motion(t):
        if 4.0 <= t < 7.0:
            return 0.12, 0.0
        if 10.0 <= t < 13.0:
            return 0.06, 0.06 / 0.8
        return 0.06, 0.0
    _, _, _, checker = _run(ctx, config, 16.0, dict(pose_source='tf',
                                                    base_frame='tb1/base_footprint'),
                            bag=tmp_path / 'bag', motion=motion)
    episodes = checker.summary()['leader_envelope']['episodes']
    assert len(episodes) == 2, episodes
    assert 4.0 < episodes[0]['start'] < 4.6 and 7.0 < episodes[0]['end'] < 7.6
    assert abs(episodes[0]['max_speed'] - 0.12) < 0.005
    assert 10.0 < episodes[1]['start'] < 10.6 and episodes[1]['min_radius'] < 0.85
    from formation_control.nodes.checker.robot_watch import envelope_status
    status = envelope_status(checker.envelope)
    assert status.level == status.WARN and '2 episode(s)' in status.message
    result = run_in_process('analyze', tmp_path / 'bag', '--config', config, '--out',
                            tmp_path / 'report', '--no-plots')
    assert result.returncode == 0, result.stdout + result.stderr
    report = (tmp_path / 'report/report.md').read_text()
    outside = [line for line in report.splitlines() if 'leader outside its envelope' in line]
    assert len(outside) == 2, report
    assert 'from t = 4.' in outside[0] and 'up to 0.120 m/s;' in outside[0]
    assert 'turns down to 0.800 m' in outside[1] and 'm/s' not in outside[1].split(':')[-1]
    assert '## Leader (a robot)' in report and '| (38) | formation smaller' in report


def test_the_relay_takes_a_leader_from_its_tf_frame(ctx, root):
    """source_frame: the leader robot's body in map through map -> tb0/odom -> tb0/base_footprint,
    relayed at each new body transform with its stamp; a stale localisation is refused."""
    config = root / 'config/external_leader.yaml'
    node = rclpy.create_node('tb0', context=ctx)
    tf_pub = node.create_publisher(TFMessage, '/tf', 100)
    relay = LeaderRelay(context=ctx, parameter_overrides=overrides(
        config, source_frame='tb0/base_footprint', world_frame='map', qos_deadline=0.0,
        qos_liveliness_lease=0.0))
    poses = []
    from geometry_msgs.msg import PoseStamped
    node.create_subscription(PoseStamped, '/formation/leader_pose', poses.append, 50)
    executor = SingleThreadedExecutor(context=ctx)
    for n in (node, relay):
        executor.add_node(n)
    try:
        assert spin_until(executor, lambda: tf_pub.get_subscription_count() > 0, 10.0)
        for k in range(20):
            ns = T0 + k * S // 10
            transforms = [_transform('tb0/odom', 'tb0/base_footprint', ns, (0.1 * k, 0.0, 0.0))]
            if k < 10:
                transforms.append(_transform('map', 'tb0/odom', ns, (1.0, 2.0, math.pi / 2)))
            tf_pub.publish(TFMessage(transforms=transforms))
            spin_until(executor, lambda: False, 0.02)
        spin_until(executor, lambda: len(poses) >= 15, 2.0)
    finally:
        destroy(executor, (node, relay))
    # map -> odom until 0.9 s holds to 1.4 s: bodies at 0 .. 1.4 s relayed, 1.5 .. 1.9 s not
    assert len(poses) == 15 and relay.refused == 5
    last = poses[-1]
    assert last.header.frame_id == 'map'
    assert (last.header.stamp.sec * S + last.header.stamp.nanosec) == T0 + 14 * S // 10
    assert abs(last.pose.position.x - 1.0) < 1e-9 and abs(last.pose.position.y - 3.4) < 1e-9


def test_a_relay_needs_one_source_and_a_virtual_leader_needs_x_d(ctx, root):
    from formation_control.nodes.leader.virtual_leader import VirtualLeader
    from formation_control.nodes.plumbing.declared_options import StartupError
    config = root / 'config/external_leader.yaml'
    with pytest.raises(StartupError, match='exactly one of source'):
        LeaderRelay(context=ctx, parameter_overrides=overrides(config))
    with pytest.raises(StartupError, match='exactly one of source'):
        LeaderRelay(context=ctx, parameter_overrides=overrides(
            config, source='/tb0/odom', source_frame='tb0/base_link'))
    with pytest.raises(StartupError, match='trajectory.type is external'):
        VirtualLeader(context=ctx, parameter_overrides=overrides(config))


def test_a_neighbour_is_placed_through_its_own_chain(ctx, root):
    """Collision avoidance with pose_source tf: tb2's odometry (in tb2/odom) is placed in map
    through its localisation's map -> tb2/odom, as tb1 places itself."""
    config = root / 'config/external_leader.yaml'
    ctrl = FollowerController(context=ctx, namespace='/tb1', parameter_overrides=overrides(
        config, world_frame='map', pose_source='tf', base_frame='tb1/base_footprint',
        safety__enabled=True, qos_deadline=0.0, qos_liveliness_lease=0.0))
    node = rclpy.create_node('tb2', context=ctx)
    odom_pub = node.create_publisher(Odometry, '/tb2/odom', 10)
    tf_pub = node.create_publisher(TFMessage, '/tf', 100)
    executor = SingleThreadedExecutor(context=ctx)
    for n in (ctrl, node):
        executor.add_node(n)
    try:
        assert spin_until(executor, lambda: odom_pub.get_subscription_count() > 0, 10.0)
        for k in range(5):
            ns = T0 + k * S // 10
            tf_pub.publish(TFMessage(transforms=[
                _transform('map', 'tb2/odom', ns, (2.0, 1.0, math.pi / 2))]))
            spin_until(executor, lambda: False, 0.05)
            odom_pub.publish(_odometry('tb2/odom', 'tb2/base_footprint', ns, (1.0, 0.0, 0.0)))
            spin_until(executor, lambda: False, 0.05)
        rows, count = ctrl.neighbours.newest(T0 + 4 * S // 10)
    finally:
        destroy(executor, (ctrl, node))
    assert count == 1
    # 1 m ahead along tb2/odom's x, which is map's +y: (2, 2), facing +y
    assert abs(rows[0][0] - 2.0) < 1e-9 and abs(rows[0][1] - 2.0) < 1e-9
    assert ctrl.refused['neighbours'] == 0
