"""Foreign nodes on the graph, in-process on private contexts: garbage on every input never
kills a node nor reaches a robot's state; a robot follows one command source; a second leader
is not obeyed; the checker hears a publisher of any QoS and counts foreign commands apart; the
lockstep clock names what is missing instead of hanging; the recorder records the formation
only; a full disk stops the recorder and the checker cleanly."""
from __future__ import annotations

import math
import os
import random
import subprocess
import time

import pytest
import rclpy
from geometry_msgs.msg import PoseStamped, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from formation_control.bag.reader import read_raw
from formation_control.nodes.checker.checker import Checker
from formation_control.nodes.follower.follower_controller import FollowerController
from formation_control.nodes.lockstep_clock.lockstep_clock import LockstepClock
from formation_control.nodes.recording.recorder import Recorder
from formation_control.nodes.robot_sim.robot_sim import RobotSim
from ros_helpers import destroy, overrides, spin_for, spin_until
from messages import stamp

NAMES = ['r1', 'alpha', 'tb1', 'Bot_4', 'x5']


def _params(config, **extra):
    return overrides(config, formation__followers=NAMES, **extra)


GARBAGE = [math.nan, math.inf, -math.inf, 1e308, -1e308, 0.0, 1e-320, 7.0, -3.5]


def _garbage_odom(rng):
    msg = Odometry()
    stamp(msg, rng.choice([0, 1, 2**62, rng.randrange(2**40)]))
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    p.x, p.y = rng.choice(GARBAGE), rng.choice(GARBAGE)
    q.x, q.y, q.z, q.w = (rng.choice(GARBAGE) for _ in range(4))
    return msg


def _garbage_pose(rng):
    msg = PoseStamped()
    stamp(msg, rng.randrange(2**40))
    p, q = msg.pose.position, msg.pose.orientation
    p.x, p.y = rng.choice(GARBAGE), rng.choice(GARBAGE)
    q.x, q.y, q.z, q.w = (rng.choice(GARBAGE) for _ in range(4))
    return msg


def _garbage_cmd(rng):
    msg = TwistStamped()
    stamp(msg, rng.randrange(2**40))
    msg.twist.linear.x, msg.twist.angular.z = rng.choice(GARBAGE), rng.choice(GARBAGE)
    return msg


def test_message_fuzz_never_kills_a_node_nor_reaches_a_robot(ctx, config):
    """A foreign node floods every input of a realtime robot with garbage (NaN, inf, 1e308,
    zero quaternions, random stamps) while the robot runs: every node keeps running (a
    callback exception would end spin_once), the robot's pose stays finite and where its own
    (zero) commands keep it, and everything refused is counted."""
    params = _params(config, time_mode='realtime', qos_deadline=0.0, qos_liveliness_lease=0.0)
    sim = RobotSim(context=ctx, namespace='/r1', parameter_overrides=params)
    ctrl = FollowerController(context=ctx, namespace='/r1', parameter_overrides=params)
    checker = Checker(context=ctx, parameter_overrides=params)
    intruder = rclpy.create_node('intruder', context=ctx)
    pubs = [(intruder.create_publisher(Odometry, '/r1/odom', 50), _garbage_odom),
            (intruder.create_publisher(PoseStamped, '/formation/leader_pose', 50),
             _garbage_pose),
            (intruder.create_publisher(TwistStamped, '/r1/cmd_vel', 50), _garbage_cmd)]
    rng = random.Random(42)
    sent = [0]

    def flood():
        for pub, make in pubs:
            pub.publish(make(rng))
            sent[0] += 1
    intruder.create_timer(0.002, flood)
    executor = SingleThreadedExecutor(context=ctx)
    for node in (sim, ctrl, checker, intruder):
        executor.add_node(node)
    start = (sim.x, sim.y, sim.theta)
    try:
        spin_for(executor, 3.0)
        assert sent[0] > 300
        assert all(math.isfinite(v) for v in (sim.x, sim.y, sim.theta))
        # the own controller commands zero (no leader): garbage never moved the robot
        assert (sim.x, sim.y, sim.theta) == pytest.approx(start, abs=1e-9)
        assert sim.dropped['foreign'] + sim.dropped['refused'] > 100
        assert ctrl.refused['own'] > 100 and ctrl.refused['leader'] > 100
        watch = checker.robots['r1']
        assert watch.refused_states > 100
        assert watch.foreign_commands > 100 and watch.violations == []
        assert any(f['node'] == '/intruder' for f in checker.foreign_publishers())
        print(f'message fuzz: {sent[0]} garbage messages in 3 s; robot_sim dropped '
              f'{sim.dropped}, controller refused {ctrl.refused}, checker refused '
              f'{watch.refused_states} states and counted {watch.foreign_commands} foreign '
              'commands; robot moved 0 m')
    finally:
        destroy(executor, (sim, ctrl, checker, intruder))


@pytest.mark.parametrize('reliability', [ReliabilityPolicy.RELIABLE,
                                         ReliabilityPolicy.BEST_EFFORT])
def test_a_hijacking_publisher_is_dropped_and_counted(ctx, config, reliability):
    """omega = 1000 rad/s (under the absurd bar) from another node, reliable or best effort:
    the robot does not turn, the checker (which hears both QoS) counts the commands as foreign,
    names the publisher and sees no violation of the formation's own controller."""
    params = _params(config, time_mode='realtime')
    sim = RobotSim(context=ctx, namespace='/r1', parameter_overrides=params)
    ctrl = FollowerController(context=ctx, namespace='/r1', parameter_overrides=params)
    checker = Checker(context=ctx, parameter_overrides=params)
    intruder = rclpy.create_node('teleop', context=ctx)
    pub = intruder.create_publisher(TwistStamped, '/r1/cmd_vel',
                                    QoSProfile(depth=10, reliability=reliability))

    def hijack():
        msg = TwistStamped()
        msg.header.stamp = intruder.get_clock().now().to_msg()
        msg.twist.angular.z = 1000.0
        pub.publish(msg)
    intruder.create_timer(0.005, hijack)
    executor = SingleThreadedExecutor(context=ctx)
    for node in (sim, ctrl, checker, intruder):
        executor.add_node(node)
    try:
        theta = sim.theta
        spin_for(executor, 2.0)
        assert sim.theta == pytest.approx(theta, abs=1e-12)
        assert sim.dropped['foreign'] > 50
        summary = checker.summary()
        r1 = summary['robots']['r1']
        assert r1['foreign_commands'] > 50 and r1['foreign_over_omega_max'] > 50
        assert r1['foreign_max_abs_omega'] == 1000.0
        assert r1['omega_violation_steps'] == 0 and r1['commands'] > 50
        print(f'hijack ({reliability.name}): {sim.dropped["foreign"]} commands dropped by the '
              f'robot, checker: {r1["foreign_commands"]} foreign ({r1["foreign_over_omega_max"]} '
              f'over w_max, peak {r1["foreign_max_abs_omega"]}), {r1["commands"]} own, '
              f'{r1["omega_violation_steps"]} violations; theta moved '
              f'{abs(sim.theta - theta):.1e} rad')
        assert {'topic': '/r1/cmd_vel', 'node': '/teleop'} in [
            {k: f[k] for k in ('topic', 'node')} for f in summary['foreign_publishers']]
    finally:
        destroy(executor, (sim, ctrl, checker, intruder))


@pytest.mark.untimed
def test_a_command_whose_state_never_reached_the_checker_is_judged_its_own(ctx, config):
    """A busy machine loses a state on its way to the checker (the bag lacks it too) while
    the robot follows the command that answers it: with only the robot's own controller on
    its cmd_vel the command is judged (here over w_max) and counted, not called foreign; with
    another node there it is foreign, as before. A command whose state never comes is the
    robot's own only while no other node publishes on its topic."""
    from formation_control.nodes.plumbing.cdr_writers import OdometryWriter, TwistStampedWriter
    checker = Checker(context=ctx, parameter_overrides=_params(config, time_mode='realtime'))
    own = rclpy.create_node('follower_controller', namespace='/r1', context=ctx)
    own.create_publisher(TwistStamped, '/r1/cmd_vel', 10)
    odometry, command = OdometryWriter('r1/odom', 'r1/base_link'), TwistStampedWriter('r1')
    omega_max = checker.robots['r1'].omega_max
    tau_ns = 10_000_000

    def step(k, omega, state=True):
        if state:
            checker._on_odom('r1', odometry.encode(k * tau_ns, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                                                   1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
        checker._on_cmd_stamped('r1', command.encode(k * tau_ns, 0.1, 0.0, 0.0, 0.0, 0.0,
                                                     omega))
    intruder = None
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(checker)
    try:
        assert spin_until(executor, lambda: len(checker.get_publishers_info_by_topic(
            '/r1/cmd_vel')) == 1, 10.0)
        for k in range(1, 20):
            step(k, 2.0 * omega_max if k == 7 else 0.1, state=k != 7)
        watch = checker.robots['r1']
        assert (watch.commands_without_state, watch.foreign_commands) == (1, 0)
        assert watch.commands == 19 and len(watch.violation_steps) == 1
        assert checker.summary()['robots']['r1']['commands_without_state'] == 1
        # ahead of every state, and its state never comes: the robot's own at the end
        checker._on_cmd_stamped('r1', command.encode(19 * tau_ns + 5, 0.1, 0.0, 0.0, 0.0, 0.0,
                                                     2.0 * omega_max))
        checker.commands.settle_all()
        assert len(watch.violation_steps) == 2 and watch.foreign_commands == 0
        intruder = rclpy.create_node('intruder', context=ctx)
        intruder.create_publisher(TwistStamped, '/r1/cmd_vel', 10)
        assert spin_until(executor, lambda: len(checker.get_publishers_info_by_topic(
            '/r1/cmd_vel')) == 2, 10.0)
        for k in range(20, 30):
            step(k, 2.0 * omega_max if k == 25 else 0.1, state=k != 25)
        assert (watch.commands_without_state, watch.foreign_commands) == (1, 1)
        assert len(watch.violation_steps) == 2 and watch.foreign_over_omega_max == 1
        # with another node on the topic, one ahead of every state is foreign at the end (a
        # flood stamped ahead of the states was the robot's violation)
        checker._on_cmd_stamped('r1', command.encode(40 * tau_ns, 0.1, 0.0, 0.0, 0.0, 0.0,
                                                     2.0 * omega_max))
        checker.commands.settle_all()
        assert len(watch.violation_steps) == 2 and watch.foreign_over_omega_max == 2
    finally:
        executor.shutdown()
        for node in (checker, own, intruder):
            if node is not None:
                node.destroy_node()


def test_the_checker_takes_t0_from_the_reference_paths_stamp_and_ignores_garbage(ctx, config):
    """The checker reads only the stamp of /formation/reference_path, from its CDR bytes (a
    path of 400 message objects took the executor and the GIL for 5-10 ms at t = 0); bytes
    that are no path leave t = 0 as it was."""
    from nav_msgs.msg import Path as PathMsg
    from rclpy.serialization import serialize_message
    checker = Checker(context=ctx, parameter_overrides=_params(config, time_mode='realtime'))
    try:
        assert [sub.raw for sub in checker.subscriptions
                if sub.topic_name == '/formation/reference_path'] == [True]
        path = PathMsg()
        stamp(path, 12 * 10**9 + 5)
        path.poses = [PoseStamped() for _ in range(3)]
        checker._on_reference_path(serialize_message(path))
        assert checker.t0 == pytest.approx(12.000000005, abs=1e-12)
        for garbage in (b'', b'\x00\x01', b'\x00\x01\x00\x00\x05', b'\x00\x09' + bytes(14)):
            checker._on_reference_path(garbage)
            assert checker.t0 == pytest.approx(12.000000005, abs=1e-12)
    finally:
        checker.destroy_node()


def test_lockstep_accepts_a_command_only_for_the_current_step(ctx, config):
    """Commands stamped for future steps (and for no step the robot published) never win a
    step, and nothing is stored for them."""
    params = _params(config, time_mode='lockstep', use_sim_time=True)
    sim = RobotSim(context=ctx, namespace='/r1', parameter_overrides=params)
    probe = rclpy.create_node('intruder', context=ctx)
    clock = probe.create_publisher(Clock, '/clock', 10)
    cmd = probe.create_publisher(TwistStamped, '/r1/cmd_vel', 100)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(sim)
    executor.add_node(probe)
    try:
        assert spin_until(executor, lambda: clock.get_subscription_count() > 0
                          and cmd.get_subscription_count() > 0, 5.0)
        clock.publish(Clock())                       # t = 0: the robot publishes odom(0)
        spin_for(executor, 0.2)
        start = (sim.x, sim.y, sim.theta)
        for k in range(1, 101):
            msg = TwistStamped()
            stamp(msg, k * 10_000_000)
            msg.twist.angular.z = 5.0
            cmd.publish(msg)
            spin_for(executor, 0.005)
        spin_for(executor, 0.3)
        assert sim.schedule.pending == {} and sim.schedule.step == 0
        assert sim.dropped['foreign'] >= 90
        # a leap of the clock is not the lockstep clock's tick
        leap = Clock()
        leap.clock.sec = 1000
        clock.publish(leap)
        spin_for(executor, 0.2)
        assert sim.schedule.step == 0 and (sim.x, sim.y, sim.theta) == start
    finally:
        destroy(executor, (sim, probe))


def test_a_second_leader_is_not_obeyed(ctx, config):
    params = _params(config, time_mode='realtime', leader_timeout=5.0)
    ctrl = FollowerController(context=ctx, namespace='/r1', parameter_overrides=params)
    leader = rclpy.create_node('virtual_leader', context=ctx)
    other = rclpy.create_node('other_leader', context=ctx)
    real = leader.create_publisher(PoseStamped, '/formation/leader_pose', 10)
    fake = other.create_publisher(PoseStamped, '/formation/leader_pose', 10)
    t0 = time.monotonic_ns()

    def pose(pub, node, x, y):
        msg = PoseStamped()
        msg.header.stamp = node.get_clock().now().to_msg()
        msg.pose.position.x, msg.pose.position.y = x, y
        msg.pose.orientation.w = 1.0
        pub.publish(msg)
    leader.create_timer(0.01, lambda: pose(real, leader, 10.0 + 0.1 * (time.monotonic_ns() - t0)
                                           / 1e9, 0.0))
    executor = SingleThreadedExecutor(context=ctx)
    for node in (ctrl, leader, other):
        executor.add_node(node)
    try:
        assert spin_until(executor, lambda: ctrl.leader is not None, 5.0)
        # a second publisher appears while the run goes
        other.create_timer(0.01, lambda: pose(fake, other, -30.0, 40.0))
        spin_for(executor, 2.0)
        assert ctrl.leader is not None and ctrl.leader[0] == pytest.approx(10.1, abs=0.2)
        assert ctrl.refused['leader'] > 50
    finally:
        destroy(executor, (ctrl, leader, other))


@pytest.mark.untimed
def test_lockstep_clock_names_what_is_missing_instead_of_hanging(ctx, config):
    clock = LockstepClock(context=ctx, parameter_overrides=_params(
        config, time_mode='lockstep', start_timeout=1.0, wait_for_nodes=['checker']))
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(clock)
    try:
        assert spin_until(executor, lambda: clock.done, 5.0)
        assert '/virtual_leader <- /clock' in clock.failed
        assert '/tb1/robot_sim <- /clock' in clock.failed
        assert 'checker <- /Bot_4/cmd_vel' in clock.failed
    finally:
        destroy(executor, (clock,))


def test_recorder_records_the_formation_only(ctx, config, tmp_path):
    rec = Recorder(context=ctx, parameter_overrides=_params(config, output=str(tmp_path / 'b')))
    other = rclpy.create_node('someone', context=ctx)
    pubs = {t: other.create_publisher(Odometry, t, 10)
            for t in ('/r1/odom', '/robot1/odom', '/intruder/odom', '/formation/extra')}
    timer = other.create_timer(0.02, lambda: [p.publish(Odometry()) for p in pubs.values()])
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(rec)
    executor.add_node(other)
    try:
        spin_for(executor, 2.0)
        timer.cancel()
        assert rec.finish() == 0
        topics = {m.topic for m in read_raw(tmp_path / 'b').messages}
        assert topics == {'/r1/odom'}
    finally:
        destroy(executor, (rec, other))


@pytest.fixture
def full_disk(tmp_path):
    """A 256 KiB tmpfs (root only): a disk that fills up."""
    mount = tmp_path / 'small'
    mount.mkdir()
    if os.geteuid() != 0 or subprocess.run(
            ['mount', '-t', 'tmpfs', '-o', 'size=256k', 'tmpfs', str(mount)],
            capture_output=True).returncode != 0:
        pytest.skip('needs root to mount a small tmpfs')
    yield mount
    subprocess.run(['umount', '-l', str(mount)], check=False)


def test_full_disk_stops_the_recorder_and_the_checker_cleanly(ctx, config, full_disk):
    rec = Recorder(context=ctx, parameter_overrides=_params(
        config, output=str(full_disk / 'bag'), compression='none', chunk_size=4096))
    checker = Checker(context=ctx, parameter_overrides=_params(
        config, summary_path=str(full_disk / 'summary.json')))
    other = rclpy.create_node('robot_sim', namespace='/r1', context=ctx)
    pub = other.create_publisher(Odometry, '/r1/odom', 100)
    msg = Odometry()
    msg.pose.pose.orientation.w = 1.0
    count = [0]

    def send():
        for _ in range(20):
            count[0] += 1
            stamp(msg, count[0] * 10_000_000)
            pub.publish(msg)
    other.create_timer(0.005, send)
    executor = SingleThreadedExecutor(context=ctx)
    for node in (rec, checker, other):
        executor.add_node(node)
    try:
        assert spin_until(executor, lambda: bool(rec.failed), 30.0)
        assert 'space' in rec.failed.lower()
        spin_for(executor, 0.3)                       # it goes on receiving, without a fault
        assert rec.finish() == 1
        raw = read_raw(full_disk / 'bag')             # readable up to its last chunk
        assert raw.truncated and len(raw.messages) > 100
        assert checker.finish() == 1                   # no room for the summary: one line
        assert not (full_disk / 'summary.json').exists()
    finally:
        destroy(executor, (rec, checker, other))


@pytest.mark.untimed
def test_the_option_table_is_what_the_nodes_declare(ctx, config, tmp_path):
    """``NODE_OPTIONS`` (what the argument check and the config validator accept) equals the
    parameters the package's nodes declare, beyond the scenario's and ROS's own."""
    from formation_control.core.config.parser import ROS_OPTIONS, SCHEMA_BY_NAME
    from formation_control.core.options.option_tables import NODE_OPTIONS
    from formation_control.nodes.one_process.all_nodes import FormationOptions
    from formation_control.nodes.live.foxglove_bridge import FoxgloveBridge
    from formation_control.nodes.recording.replay import Replay
    from formation_control.nodes.leader.virtual_leader import VirtualLeader
    from formation_control.nodes.leader.leader_relay import LeaderRelay
    from formation_control.nodes.plumbing.runtime import declare_executor
    from bag_helpers import small_command_bag
    small_command_bag(tmp_path / 'bag', 10)
    params = _params(config, output=str(tmp_path / 'rec'), bag=str(tmp_path / 'bag'))
    nodes = [VirtualLeader(context=ctx, parameter_overrides=params),
             RobotSim(context=ctx, namespace='/r1', parameter_overrides=params),
             FollowerController(context=ctx, namespace='/r1', parameter_overrides=params),
             LeaderRelay(context=ctx, parameter_overrides=params + [
                 rclpy.parameter.Parameter('source', value='/tb0/odom')]),
             Checker(context=ctx, parameter_overrides=params),
             LockstepClock(context=ctx, parameter_overrides=params),
             Recorder(context=ctx, parameter_overrides=params),
             Replay(context=ctx, parameter_overrides=params),
             FormationOptions(context=ctx, parameter_overrides=params),
             FoxgloveBridge(context=ctx, parameter_overrides=[
                 rclpy.parameter.Parameter('port', value=0)])]
    declared = set()
    try:
        for node in nodes:
            if not node.has_parameter('executor'):
                declare_executor(node)
            declared |= set(node.list_parameters([], 0).names)
    finally:
        nodes[-1].finish()
        for node in nodes:
            node.destroy_node()
    own = {n for n in declared if n not in SCHEMA_BY_NAME and n not in ROS_OPTIONS
           and not n.startswith('qos_overrides.')}
    assert own == set(NODE_OPTIONS)


class StandInRobot(rclpy.node.Node):
    """A robot the formation did not start (a diff_drive_controller stand-in, written apart
    from robot_sim): geometry_msgs/Twist in, nav_msgs/Odometry out on diff_drive_controller/*,
    its own Euler integration at 100 Hz in its own odom frame (odom -> base_footprint), starting
    at that frame's origin."""

    def __init__(self, **kwargs):
        super().__init__('diff_drive_controller', **kwargs)
        from geometry_msgs.msg import Twist
        self.x = self.y = self.yaw = 0.0
        self.v = self.w = 0.0
        self.create_subscription(Twist, 'diff_drive_controller/cmd_vel', self._on_cmd, 10)
        self.pub = self.create_publisher(Odometry, 'diff_drive_controller/odom', 10)
        self.last = None
        self.create_timer(0.01, self._tick)

    def _on_cmd(self, msg):
        self.v, self.w = msg.linear.x, msg.angular.z

    def _tick(self):
        now = time.monotonic()
        if self.last is not None:
            dt = now - self.last
            self.x += self.v * math.cos(self.yaw) * dt
            self.y += self.v * math.sin(self.yaw) * dt
            self.yaw += self.w * dt
        self.last = now
        msg = Odometry()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = 'odom'
        msg.child_frame_id = 'base_footprint'
        msg.pose.pose.position.x, msg.pose.pose.position.y = self.x, self.y
        msg.pose.pose.orientation.z = math.sin(self.yaw / 2)
        msg.pose.pose.orientation.w = math.cos(self.yaw / 2)
        self.pub.publish(msg)


def test_drives_a_robot_it_did_not_start(ctx, tmp_path):
    """follower_controller with odom_origin, unstamped commands and standard remapping drives
    the stand-in robot on its slot: the formation error stays within b_D."""
    import yaml
    from formation_control.core.config.parser import load_scenario
    from formation_control.core.reference.feasibility import check_scenario
    from formation_control.core.control.slots import slot_goal
    from formation_control.core.inputs.frames import odom_to_world
    from formation_control.nodes.leader.virtual_leader import VirtualLeader
    from conftest import CONFIG
    tree = yaml.safe_load((CONFIG / 'example2_pentagon.yaml').read_text())
    formation = tree['/**']['ros__parameters']['formation']
    formation.update(followers=['tb'], angles=[0.0])
    del formation['initial_poses']                 # the robot starts on its slot
    config = tmp_path / 'tb.yaml'
    config.write_text(yaml.safe_dump(tree))
    sc = load_scenario(config)
    origin = sc.formation.initial_poses[0]         # where the robot's odom frame lies
    b_D = check_scenario(sc).bounds['tb'].b_D
    params = overrides(config, time_mode='realtime')
    leader = VirtualLeader(context=ctx, parameter_overrides=params)
    ctrl = FollowerController(
        context=ctx, namespace='/tb', parameter_overrides=params + [
            rclpy.parameter.Parameter('odom_origin', value=list(origin)),
            rclpy.parameter.Parameter('enable_stamped_cmd_vel', value=False)],
        cli_args=['--ros-args', '-r', 'cmd_vel:=diff_drive_controller/cmd_vel',
                  '-r', 'odom:=diff_drive_controller/odom'])
    robot = StandInRobot(context=ctx, namespace='/tb')
    executor = SingleThreadedExecutor(context=ctx)
    for node in (leader, ctrl, robot):
        executor.add_node(node)
    errors = []
    try:
        deadline = time.monotonic() + 8.0
        while time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.01)
            if leader.step > 100:
                x, y, _ = odom_to_world(origin, robot.x, robot.y, robot.yaw)
                gx, gy = slot_goal(*leader.pose, 2.0, 0.0)
                errors.append(math.hypot(gx - x, gy - y))
        assert ctrl.stamped is False and len(errors) > 200
        assert max(errors) < b_D, (max(errors), b_D)
        assert math.hypot(robot.x, robot.y) > 0.5           # it really drove
    finally:
        destroy(executor, (leader, ctrl, robot))


def test_a_hanging_teardown_ends_by_its_alarm():
    """Everything is saved before the teardown; if rclpy's destroy_node then hangs (in C++,
    with the GIL held), the process exits with status 14 after the grace time instead of
    waiting for the script's SIGKILL."""
    import signal
    import subprocess
    import sys
    import time
    code = ('import time\n'
            'from formation_control.nodes.plumbing.runtime import arm_teardown_alarm\n'
            'assert arm_teardown_alarm(0.5)\n'
            'time.sleep(30)\n')
    start = time.monotonic()
    proc = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          timeout=20)
    # a normal exit with the alarm's status, not a death by the signal
    assert proc.returncode == int(signal.SIGALRM) == 14, proc.stderr
    assert time.monotonic() - start < 20       # well before the 30 s sleep would end
