"""Bad input and lost links, in-process on private contexts: NaN/absurd commands and leader
poses are refused and never integrated, a silent leader makes followers command zero, run-time
slot changes are validated, out-of-range options end a node with one line naming them."""
import math
import subprocess

import pytest
import rclpy
from geometry_msgs.msg import PoseStamped, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter

from formation_control.nodes.plumbing.messages import quaternion_to_yaw
from formation_control.nodes.plumbing.declared_options import StartupError
from formation_control.nodes.follower.follower_controller import FollowerController
from formation_control.nodes.robot_sim.robot_sim import RobotSim
from ros_helpers import destroy, overrides, spin_for, spin_until
from messages import odometry

EXECUTABLES = ('virtual_leader', 'robot_sim', 'follower_controller', 'checker',
               'lockstep_clock', 'recorder', 'replay', 'formation', 'simulate', 'check_formation',
               'analyze')


def _cmd(v, w, odoms=None):
    """A command; answering the newest of ``odoms`` (stamped with its stamp), as the
    formation's controller does: robot_sim follows only commands that answer its state."""
    msg = TwistStamped()
    msg.twist.linear.x = v
    msg.twist.angular.z = w
    if odoms:
        msg.header.stamp = odoms[-1].header.stamp
    return msg


def test_robot_sim_refuses_nan_and_absurd_commands(ctx, config):
    sim = RobotSim(context=ctx, namespace='/robot1', parameter_overrides=overrides(config))
    probe = rclpy.create_node('probe', context=ctx)
    odoms = []
    probe.create_subscription(Odometry, '/robot1/odom', odoms.append, 50)
    pub = probe.create_publisher(TwistStamped, '/robot1/cmd_vel', 50)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(sim)
    executor.add_node(probe)
    start = (sim.x, sim.y, sim.theta)
    try:
        assert spin_until(executor, lambda: pub.get_subscription_count() > 0 and odoms, 5.0)
        for bad in ((math.nan, 0.0), (0.1, math.inf), (1e6, 0.0)):
            pub.publish(_cmd(*bad, odoms))
            spin_for(executor, 0.3)
            assert math.isfinite(sim.x) and math.isfinite(sim.theta)
            assert (sim.x, sim.y, sim.theta) == pytest.approx(start, abs=1e-12)
            assert sim.schedule.command == (0.0, 0.0)
        assert all(math.isfinite(o.pose.pose.position.x) for o in odoms)
        # a valid command afterwards moves the robot again
        pub.publish(_cmd(0.2, 0.0, odoms))
        spin_for(executor, 0.3)
        assert math.hypot(sim.x - start[0], sim.y - start[1]) > 1e-3
    finally:
        destroy(executor, [sim, probe])


def test_robot_sim_stops_when_commands_stop(ctx, config):
    sim = RobotSim(context=ctx, namespace='/robot1', parameter_overrides=overrides(
        config) + [Parameter('cmd_vel_timeout', value=0.2)])
    probe = rclpy.create_node('probe', context=ctx)
    pub = probe.create_publisher(TwistStamped, '/robot1/cmd_vel', 50)
    odoms = []
    probe.create_subscription(Odometry, '/robot1/odom', odoms.append, 50)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(sim)
    executor.add_node(probe)
    try:
        assert spin_until(executor, lambda: pub.get_subscription_count() > 0 and odoms, 5.0)
        pub.publish(_cmd(0.3, 0.0, odoms))
        assert spin_until(executor, lambda: sim.v > 0.0, 2.0)
        assert spin_until(executor, lambda: sim.v == 0.0, 2.0)   # 0.2 s without a command
        x = sim.x
        spin_for(executor, 0.3)
        assert sim.x == x
    finally:
        destroy(executor, [sim, probe])


def _leader_pose(x, y, yaw=0.0, qw=None):
    msg = PoseStamped()
    msg.pose.position.x = x
    msg.pose.position.y = y
    msg.pose.orientation.z = math.sin(yaw / 2)
    msg.pose.orientation.w = math.cos(yaw / 2) if qw is None else qw
    return msg


def _odom(x, y):
    return odometry(x=x, y=y)


def _controller_rig(ctx, config, **extra):
    ctrl = FollowerController(context=ctx, namespace='/robot1', parameter_overrides=overrides(
        config) + [Parameter(k, value=v) for k, v in extra.items()])
    probe = rclpy.create_node('probe', context=ctx)
    cmds = []
    probe.create_subscription(TwistStamped, '/robot1/cmd_vel', cmds.append, 50)
    leader_pub = probe.create_publisher(PoseStamped, '/formation/leader_pose', 50)
    odom_pub = probe.create_publisher(Odometry, '/robot1/odom', 50)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(ctrl)
    executor.add_node(probe)
    assert spin_until(executor, lambda: leader_pub.get_subscription_count() > 0
                      and odom_pub.get_subscription_count() > 0
                      and ctrl.cmd_pub.get_subscription_count() > 0, 5.0)
    return ctrl, probe, executor, cmds, leader_pub, odom_pub


def _exchange(executor, cmds, odom_pub, count=1):
    """Send one odom, wait for the command it causes."""
    before = len(cmds)
    odom_pub.publish(_odom(0.0, 0.0))
    assert spin_until(executor, lambda: len(cmds) > before, 2.0)
    return cmds[-1].twist


def test_follower_refuses_bad_leader_pose_and_keeps_the_last_good(ctx, config):
    ctrl, probe, executor, cmds, leader_pub, odom_pub = _controller_rig(
        ctx, config, leader_timeout=10.0)
    try:
        leader_pub.publish(_leader_pose(5.0, 0.0))
        assert spin_until(executor, lambda: ctrl.leader is not None, 2.0)
        good = ctrl.leader
        for bad in (_leader_pose(math.nan, 0.0), _leader_pose(1e12, 0.0),
                    _leader_pose(1.0, 1.0, qw=7.0)):
            leader_pub.publish(bad)
            spin_for(executor, 0.2)
            assert ctrl.leader == good
        twist = _exchange(executor, cmds, odom_pub)
        assert math.isfinite(twist.linear.x) and twist.linear.x > 0.0
    finally:
        destroy(executor, [ctrl, probe])


def test_silent_leader_makes_the_follower_command_zero(ctx, config):
    ctrl, probe, executor, cmds, leader_pub, odom_pub = _controller_rig(
        ctx, config, leader_timeout=0.3)
    try:
        leader_pub.publish(_leader_pose(5.0, 0.0))
        assert spin_until(executor, lambda: ctrl.leader is not None, 2.0)
        moving = _exchange(executor, cmds, odom_pub)
        assert moving.linear.x > 0.1
        spin_for(executor, 0.5)                   # leader silent > leader_timeout
        stopped = _exchange(executor, cmds, odom_pub)
        assert (stopped.linear.x, stopped.angular.z) == (0.0, 0.0)
        # the leader returns: the estimator restarts (theta_d memory cleared), motion resumes
        restarts = ctrl.estimator_restarts
        leader_pub.publish(_leader_pose(5.0, 0.0))
        assert spin_until(executor, lambda: ctrl.estimator_restarts == restarts + 1, 2.0)
        resumed = _exchange(executor, cmds, odom_pub)
        assert resumed.linear.x > 0.1
        assert abs(resumed.angular.z) <= ctrl.scenario.robot.omega_max
    finally:
        destroy(executor, [ctrl, probe])


@pytest.mark.untimed
def test_slot_change_validated_and_refusal_keeps_old_slot(ctx, config):
    ctrl, probe, executor, *_ = _controller_rig(ctx, config)
    try:
        old = ctrl.slot
        for name, value in (('slot_radius', -1.0), ('slot_radius', math.nan),
                            ('slot_angle', 100.0), ('slot_radius', 'wide'),
                            ('slot_offset', [1.0, 2.0, 3.0])):
            result = ctrl.set_parameters([Parameter(name, value=value)])[0]
            assert not result.successful, (name, value)
            assert name in result.reason
            assert ctrl.slot == old
        assert ctrl.set_parameters([Parameter('slot_radius', value=3)])[0].successful
        assert ctrl.slot.radius == 3.0 and ctrl.slot.angle == old.angle
        assert ctrl.set_parameters([Parameter('slot_offset', value=[0.0, -2.0])])[0].successful
        assert ctrl.slot.radius == pytest.approx(2.0)
        assert ctrl.slot.angle == pytest.approx(-math.pi / 2)
    finally:
        destroy(executor, [ctrl, probe])


@pytest.mark.untimed
def test_slot_given_at_startup_is_in_force_and_shown(ctx, config):
    """A slot option given at start-up goes through the same check and sets the slot; the
    slot in force is what the parameters say (as `ros2 param get` shows it)."""
    plain = FollowerController(context=ctx, namespace='/robot1',
                               parameter_overrides=overrides(config))
    moved = FollowerController(context=ctx, namespace='/robot2', parameter_overrides=overrides(
        config) + [Parameter('slot_offset', value=[-1.0, 0.0])])
    try:
        slot = plain.scenario.formation.slots[0]
        assert plain.slot == slot
        assert plain.get_parameter('slot_radius').value == slot.radius
        assert plain.get_parameter('slot_angle').value == slot.angle
        assert moved.slot.radius == pytest.approx(1.0)
        assert moved.slot.angle == pytest.approx(math.pi)
        assert moved.get_parameter('slot_angle').value == pytest.approx(math.pi)
    finally:
        plain.destroy_node()
        moved.destroy_node()
    with pytest.raises(StartupError, match=r'slot_radius = -2.0: must be in \[0, 1e6\] m'):
        FollowerController(context=ctx, namespace='/robot1', parameter_overrides=overrides(
            config) + [Parameter('slot_radius', value=-2.0)])


@pytest.mark.untimed
def test_unknown_follower_name_refused(ctx, config):
    with pytest.raises(StartupError, match='robot_name'):
        RobotSim(context=ctx, namespace='/robot9', parameter_overrides=overrides(config))


@pytest.mark.parametrize('exe, option', [('robot_sim', 'cmd_vel_timeout:=-1.0'),
                                         ('follower_controller', 'leader_timeout:=abc'),
                                         ('virtual_leader', 'time_mode:=fast'),
                                         ('lockstep_clock', 'run_duration:=-5')])
@pytest.mark.untimed
def test_bad_option_at_startup_is_one_line_naming_it(ros_env, config, exe, option):
    proc = subprocess.run(['ros2', 'run', 'formation_control', exe, '--ros-args',
                           '--params-file', str(config), '-r', '__ns:=/robot1', '-p', option],
                          env=ros_env, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2, proc.stderr
    errors = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(errors) == 1, proc.stderr
    assert option.split(':=')[0] in errors[0]
    assert 'Traceback' not in proc.stderr


@pytest.mark.untimed
def test_bad_scenario_value_refused_with_its_name(ros_env, config):
    proc = subprocess.run(['ros2', 'run', 'formation_control', 'virtual_leader', '--ros-args',
                           '--params-file', str(config), '-p', 'controller.eta_v:=-2.0'],
                          env=ros_env, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert 'controller.eta_v' in proc.stderr and 'Traceback' not in proc.stderr


@pytest.mark.parametrize('exe', EXECUTABLES)
@pytest.mark.untimed
def test_every_executable_has_help(ros_env, exe):
    proc = subprocess.run(['ros2', 'run', 'formation_control', exe, '--help'], env=ros_env,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert 'usage' in proc.stdout.lower()
    assert 'Traceback' not in proc.stderr
    from formation_control.core.options.option_tables import PROCESS, TABLES
    for option in TABLES.get(exe, ()) + (PROCESS if exe in TABLES else ()):
        assert f'  {option.name} (' in proc.stdout, option.name     # the node's whole table


@pytest.mark.untimed
def test_yaw_helper_roundtrip():
    from formation_control.nodes.plumbing.messages import yaw_to_quaternion
    for yaw in (-3.0, -1.0, 0.0, 2.5):
        assert quaternion_to_yaw(yaw_to_quaternion(yaw)) == pytest.approx(yaw)


def test_leader_writes_its_ready_file_at_t0(ctx, config, tmp_path):
    """What the scripts wait for instead of a log line: a file, written once, at t = 0."""
    import json
    from formation_control.nodes.leader.virtual_leader import VirtualLeader
    ready = tmp_path / 'leader_started.json'
    with pytest.raises(StartupError, match='ready_file'):
        VirtualLeader(context=ctx, parameter_overrides=overrides(
            config, ready_file=str(tmp_path / 'no' / 'such' / 'dir' / 'x.json')))
    leader = VirtualLeader(context=ctx, parameter_overrides=overrides(
        config, ready_file=str(ready)))
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(leader)
    try:
        assert spin_until(executor, ready.exists, 3.0)
        content = json.loads(ready.read_text())
        assert content['time_mode'] == 'realtime' and content['t0_stamp_ns'] > 0
        assert not (tmp_path / 'leader_started.json.part').exists()
    finally:
        destroy(executor, [leader])


@pytest.mark.parametrize('config_name', ['example2_pentagon.yaml', 'goals_pentagon.yaml'])
def test_the_realtime_leaders_first_state_is_not_held_back_at_t0(ctx, root, tmp_path,
                                                                 config_name):
    """At t = 0 the realtime leader publishes the reference path, then its first state, then
    writes its ready file. Building the path there (400 message objects, a whole tau of
    Python) held the first pose back 20-110 ms, and every follower started that much behind
    the offline run (D 1-6.7 cm off it): the path is computed before t = 0 and sent as CDR.
    Measured in CPU time of the thread, which a busy machine does not stretch. The bytes say
    what the message objects said, a plan's per-pose stamps too."""
    import json
    import time
    from nav_msgs.msg import Path as PathMsg
    from rclpy.serialization import deserialize_message
    from formation_control.nodes.leader.virtual_leader import VirtualLeader
    ready = tmp_path / 'leader_started.json'
    config = root / 'config' / config_name
    leader = VirtualLeader(context=ctx, parameter_overrides=overrides(config,
                                                                      ready_file=str(ready)))
    objects = VirtualLeader(context=ctx, parameter_overrides=overrides(
        config, serialized_publish=False))
    seen = []
    for node in (leader, objects):
        path_pub = node.outputs.path_pub
        path_pub.publish = lambda m, pub=path_pub.publish: (seen.append(('path', m)), pub(m))
    for node in (leader, objects):
        states = node.outputs.publish
        node.outputs.publish = lambda stamp, states=states: (
            seen.append(('state', time.thread_time(), ready.exists())), states(stamp))

    def ns(stamp):
        return stamp.sec * 10**9 + stamp.nanosec
    try:
        started = time.thread_time()
        leader._on_timer()                                    # t = 0
        assert [kind for kind, *_ in seen] == ['path', 'state'] and ready.exists()
        assert not seen[1][2], 'the first state waited for the ready file'
        t0 = json.loads(ready.read_text())['t0_stamp_ns']
        first = seen[1][1] - started
        started = time.thread_time()
        objects._on_timer()                 # message objects: what held the first state back
        assert [kind for kind, *_ in seen[2:]] == ['path', 'state']
        # 1.3 against 5.8 ms here, 0.23 (the objects built at t = 0: 10 ms, and 1.0)
        assert first < 0.5 * (seen[3][1] - started), 'the first state waited for the path'
        sent, built = deserialize_message(seen[0][1], PathMsg), seen[2][1]
        assert ns(sent.header.stamp) == t0
        shift = t0 - ns(built.header.stamp)                   # the other leader's own t = 0
        built.header.stamp = sent.header.stamp
        for pose in built.poses:
            if 'goals' in config_name:                      # a plan: stamped from t = 0
                pose.header.stamp.sec, pose.header.stamp.nanosec = divmod(
                    ns(pose.header.stamp) + shift, 10**9)
            else:
                assert ns(pose.header.stamp) == 0
        assert len(sent.poses) == 400 and sent == built
    finally:
        leader.destroy_node()
        objects.destroy_node()


def test_robot_sim_names_a_foreign_cmd_vel_publisher_and_looks_up_infos_only_on_change(
        ctx, config):
    """The publishers' infos are read when their count changes (a second look at an unchanged
    graph costs one count), and a foreign publisher is still named once it appears."""
    sim = RobotSim(context=ctx, namespace='/robot1', parameter_overrides=overrides(config))
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(sim)
    looks = []
    infos = sim.get_publishers_info_by_topic

    def counted(topic):
        looks.append(topic)
        return infos(topic)
    sim.get_publishers_info_by_topic = counted
    filter_ = sim.commands
    try:
        filter_.check_publishers()
        filter_.check_publishers()
        assert len(looks) == 1 and not filter_.foreign_nodes      # nothing changed: no infos
        teleop = rclpy.create_node('teleop', context=ctx)
        teleop.create_publisher(TwistStamped, '/robot1/cmd_vel', 10)
        assert spin_until(executor, lambda: sim.count_publishers('/robot1/cmd_vel') == 1, 5.0)

        def named():
            filter_.check_publishers()
            return filter_.foreign_nodes == {'/teleop'}
        assert spin_until(executor, named, 5.0)
        before = len(looks)
        filter_.check_publishers()
        assert len(looks) == before                            # named, unchanged: no infos
        teleop.destroy_node()
    finally:
        destroy(executor, [sim])
