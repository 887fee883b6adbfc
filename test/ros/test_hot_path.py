"""The compiled hot paths (core.hot_path) publish the same bytes as the Python paths they
replace, message by message, and hand every message that is not plain to the Python path:
refused fields, jumps, a repeated stamp, another encoding, a leader gone silent."""
import json
import math
import threading
import time

import numpy as np
import pytest
from nav_msgs.msg import Path
from rclpy.serialization import deserialize_message, serialize_message

from formation_control.core.hot_path.compiled import compiled, wait_loaded
from formation_control.core.hot_path.outcome import Outcome
from formation_control.core.hot_path.robot_path import stamped_command
from formation_control.nodes.follower.follower_controller import FollowerController
from formation_control.nodes.plumbing.cdr_writers import (clock_bytes, OdometryWriter,
                                                          PoseStampedWriter, TwistStampedWriter)
from formation_control.nodes.robot_sim.robot_sim import RobotSim
from ros_helpers import overrides

pytestmark = pytest.mark.untimed   # no wall-clock rate is judged: may share the machine

MS = 1_000_000
TAU_NS = 10 * MS


class Sent:
    """Stands in for a publisher: keeps what would be published."""

    def __init__(self):
        self.messages = []

    def publish(self, data):
        """Bytes as they are; a message object serialised now (it is refilled later)."""
        self.messages.append(bytes(data) if isinstance(data, (bytes, bytearray))
                             else serialize_message(data))


def _never(*args):
    """A compiled check that hands every message to the Python path."""
    return (Outcome.NOT_PLAIN, 0, 0.0, 0.0, 0.0)


def _follower(ctx, config, compiled_path, mode='realtime'):
    node = FollowerController(context=ctx, namespace='robot1', parameter_overrides=overrides(
        config, time_mode=mode, robot_name='robot1', use_sim_time=mode == 'lockstep'))
    assert wait_loaded(300)                   # the compiled paths load in the background
    if not compiled_path:
        node.compiled.odometry = None
        node.compiled.pose = _never
        node.compiled.lockstep = None
        if mode == 'lockstep':
            node.schedule.encoded = None
    if mode == 'realtime':
        # a busy machine must not make the leader look silent between two calls of a test
        node.schedule.predictor.timeout = 60.0
    node.cmd_pub = node.output.publisher = Sent()
    return node


def _odometry_stream(writer, x0, y0, refused=True):
    """Odometry of a robot driving a curve, with the cases the compiled path must hand on
    (without the refused ones: a lockstep step waits for a pose it can use)."""
    big = OdometryWriter('robot1/odom', 'robot1/base_link')
    out = []
    for k in range(1, 300):
        x, y, yaw = x0 + 0.004 * k, y0 + 0.002 * k, 0.01 * k
        qz, qw = math.sin(yaw / 2), math.cos(yaw / 2)
        data = writer.encode(k * TAU_NS, x, y, 0.0, 0.0, 0.0, qz, qw, 0.4, 0.0, 0.0, 0.0, 0.0,
                             0.3)
        if k == 50 and refused:
            data = big.encode(k * TAU_NS, math.nan, y, 0.0, 0.0, 0.0, qz, qw, 0.0, 0.0, 0.0,
                              0.0, 0.0, 0.0)                   # refused: not finite
        elif k == 120:
            data = writer.encode(k * TAU_NS, x + 5.0, y, 0.0, 0.0, 0.0, qz, qw, 0.0, 0.0, 0.0,
                                 0.0, 0.0, 0.0)                # a jump: the estimator restarts
        elif k == 200:
            out.append(data)                                  # the same stamp again
        elif k == 250 and refused:
            data = b'\x00\x00' + data[2:]                      # big endian: the Python path
        out.append(data)
    return out


def _run(ctx, config, compiled_path, mode='realtime'):
    node = _follower(ctx, config, compiled_path, mode)
    steps = []
    if mode == 'lockstep' and compiled_path:
        encoded = node.schedule.encoded
        assert encoded is not None                # loaded: the steps take the compiled call
        node.schedule.encoded = lambda *args: steps.append(args[0]) or encoded(*args)
    leader = PoseStampedWriter('world')
    odometry = OdometryWriter('robot1/odom', 'robot1/base_link')
    stream = _odometry_stream(odometry, 1.0, -1.0, refused=mode == 'realtime')
    for k, data in enumerate(stream, start=1):
        node.on_leader_pose(leader.encode(k * TAU_NS, 0.003 * k, 0.001 * k, 0.0, 0.0, 0.0,
                                          math.sin(0.005 * k), math.cos(0.005 * k)))
        node._on_odom(data)
    if compiled_path:
        # every call had the types of the warm-up: nothing compiled twice (a second compile
        # stalls the executor for seconds on a cold cache)
        assert len(node.compiled.pose.signatures) == 1
        if mode == 'realtime':
            assert len(node.compiled.odometry.signatures) == 1
        else:
            assert len(node.compiled.lockstep.signatures) == 1
            # every step but the first ones of a stream (its heading starts in Python)
            assert len(steps) >= len(node.cmd_pub.messages) - 5
    sent = node.cmd_pub.messages
    state = (node.heading, node.controller.theta_d_prev, node.estimator_restarts,
             dict(node.refused), node.inputs.gates['own'].last)
    node.destroy_node()
    return sent, state


def test_the_compiled_follower_publishes_what_the_python_path_publishes(ctx, config):
    fast, fast_state = _run(ctx, config, True)
    slow, slow_state = _run(ctx, config, False)
    assert len(fast) == len(slow) > 250
    assert fast == slow                                   # bit for bit
    assert fast_state == slow_state
    # the jump restarts (7); the NaN and the big-endian bytes (garbage read so) are refused
    assert fast_state[2] >= 1 and fast_state[3]['own'] == 2


def test_the_lockstep_follower_checks_poses_and_commands_as_the_python_path(ctx, config):
    fast, fast_state = _run(ctx, config, True, 'lockstep')
    slow, slow_state = _run(ctx, config, False, 'lockstep')
    assert len(fast) == len(slow) > 190     # until the leader runs ahead of the repeated stamp
    assert fast == slow
    assert fast_state == slow_state


def test_the_follower_takes_the_compiled_path_for_plain_odometry(ctx, config):
    node = _follower(ctx, config, True)
    calls = []
    compiled_call = node.compiled.odometry
    node.compiled.odometry = lambda *args: calls.append(compiled_call(*args)[0]) or (
        compiled_call(*args))
    leader = PoseStampedWriter('world')
    odometry = OdometryWriter('robot1/odom', 'robot1/base_link')
    for k, data in enumerate(_odometry_stream(odometry, 1.0, -1.0)[:40], start=1):
        node.on_leader_pose(leader.encode(k * TAU_NS, 0.003 * k, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0))
        node._on_odom(data)
    node.destroy_node()
    # the first message starts the stream and the heading in Python; the rest are plain
    assert calls.count(Outcome.DONE) == 39     # the first starts the stream in Python


def test_a_silent_leader_takes_the_python_path(ctx, config):
    node = _follower(ctx, config, True)
    node.schedule.predictor.timeout = 0.05             # then a sleep of 0.1 s: always silent
    leader = PoseStampedWriter('world')
    odometry = OdometryWriter('robot1/odom', 'robot1/base_link')
    stream = _odometry_stream(odometry, 1.0, -1.0)
    node.on_leader_pose(leader.encode(TAU_NS, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0))
    node._on_odom(stream[0])
    node._on_odom(stream[1])
    time.sleep(0.1)
    node._on_odom(stream[2])
    node.destroy_node()
    last = TwistStampedWriter('robot1/base_link').encode(3 * TAU_NS, 0.0, 0.0, 0.0, 0.0, 0.0,
                                                         0.0)
    assert node.cmd_pub.messages[-1] == last              # zero, from the Python path


def test_robot_sim_steps_and_encodes_as_the_python_path(ctx, config):
    """Lockstep: the compiled step and its four messages equal DiffDriveState.step and the
    struct writers', with a command that saturates the wheels."""
    def run(serialized):
        node = RobotSim(context=ctx, namespace='robot1', parameter_overrides=overrides(
            config, time_mode='lockstep', robot_name='robot1', use_sim_time=True,
            serialized_publish=True))
        assert wait_loaded(300)
        node.serialized = serialized
        out = node.outputs
        pubs = [Sent() for _ in range(5)]
        out.odom_pub, out.tf_pub, out.joint_pub, out.wheel_cmd_pub, out.path_pub = pubs
        cmd = TwistStampedWriter('robot1/base_link')
        node._on_clock(clock_bytes(0))
        for k in range(1, 450):
            node._on_cmd_stamped(cmd.encode((k - 1) * TAU_NS, 0.05 * (k % 7), 0.0, 0.0, 0.0,
                                            0.0, 3.0 * math.sin(0.1 * k)))
            node._on_clock(clock_bytes(k * TAU_NS))
        node.destroy_node()
        return pubs

    fast, slow = run(True), run(False)
    from formation_control.core.hot_path import compiled as hot
    for function in hot._COMPILED.values():
        assert len(function.signatures) == 1, function
    for compiled_sent, python_sent in zip(fast[:4], slow[:4]):
        assert len(compiled_sent.messages) == len(python_sent.messages) > 400
        assert compiled_sent.messages == python_sent.messages
    # the path: packed here, serialised by rclpy there (whose padding bytes are not zeroed)
    assert len(fast[4].messages) == len(slow[4].messages) == 3
    for packed, serialized in zip(fast[4].messages, slow[4].messages):
        assert deserialize_message(packed, Path) == deserialize_message(serialized, Path)


def test_a_node_starts_on_the_python_path_and_takes_the_compiled_one_once_loaded(ctx, config):
    """A node does not wait for numba: its first messages take the Python path."""
    from formation_control.core.hot_path.received_pose import received_pose
    from formation_control.core.hot_path.compiled import load_in_background
    blocked = threading.Event()
    # the loader thread held up until the end of the test's first part
    load_in_background(received_pose, (np.frombuffer(b'', np.uint8), True),
                       lambda _: blocked.wait(60), print)
    node = FollowerController(context=ctx, namespace='robot1', parameter_overrides=overrides(
        config, time_mode='realtime', robot_name='robot1'))
    assert node.compiled.pose is None and node.compiled.odometry is None
    node.cmd_pub = node.output.publisher = Sent()
    leader = PoseStampedWriter('world')
    stream = _odometry_stream(OdometryWriter('robot1/odom', 'robot1/base_link'), 1.0, -1.0)
    for k, data in enumerate(stream[:3], start=1):
        node.on_leader_pose(leader.encode(k * TAU_NS, 0.003 * k, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0))
        node._on_odom(data)
    assert len(node.cmd_pub.messages) == 3                 # answered on the Python path
    blocked.set()
    assert wait_loaded(300)
    assert node.compiled.pose is not None and node.compiled.odometry is not None
    node.destroy_node()


def test_the_compiled_command_read_refuses_what_command_problem_refuses():
    read = compiled(stamped_command)
    writer = TwistStampedWriter('robot1/base_link')
    limits = (0.5, 4.0)

    def outcome(stamp, v, omega):
        return read(np.frombuffer(writer.encode(stamp, v, 0.0, 0.0, 0.0, 0.0, omega),
                                  np.uint8), *limits)

    assert outcome(5, 0.2, 1.0) == (Outcome.DONE, 5, 0.2, 1.0)
    assert outcome(5, math.inf, 1.0)[0] == Outcome.REFUSED
    assert outcome(5, 0.2, 401.0)[0] == Outcome.REFUSED
    assert outcome(-5, 0.2, 1.0)[0] == Outcome.REFUSED
    assert read(np.frombuffer(b'\x00\x01\x00\x00' + b'\x00' * 10, np.uint8),
                *limits)[0] == Outcome.NOT_READ
    assert read(np.zeros(0, np.uint8), *limits)[0] == Outcome.NOT_READ


def _checker_verdicts(ctx, config, compiled_path):
    """robot1's summary entry from a checker fed 199 states and the commands that answer
    them: over w_max, saturated, not finite, repeated, foreign, big endian."""
    from formation_control.nodes.checker.checker import Checker
    node = Checker(context=ctx, parameter_overrides=overrides(config, time_mode='realtime'))
    assert wait_loaded(300)
    taken = [0]
    if compiled_path:
        judge = node.commands.judge

        def counted(*args):
            taken[0] += 1
            return judge(*args)
        node.commands.judge = counted
    else:
        node.commands.judge = None
    robot = node.scenario.robot
    odometry = OdometryWriter('robot1/odom', 'robot1/base_link')
    command = TwistStampedWriter('robot1/base_link')
    fast = 1.2 * robot.max_wheel_speed * robot.wheel_radius      # a wheel past its limit
    for k in range(1, 200):
        node._on_odom('robot1', odometry.encode(k * TAU_NS, 0.01 * k, 0.0, 0.0, 0.0, 0.0, 0.0,
                                                1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
        v, omega = 0.05, 0.3 * robot.omega_max
        if k in (50, 51, 52):
            omega = (1.1 + 0.1 * (k - 50)) * robot.omega_max      # over w_max, 3 steps
        elif 100 <= k < 104:
            v = fast
        elif k == 80:
            omega = math.nan
        data = command.encode(k * TAU_NS, v, 0.0, 0.0, 0.0, 0.0, omega)
        if k == 170:
            data = b'\x00\x00' + data[2:]                       # big endian: Python
        node._on_cmd_stamped('robot1', data)
        if k == 160:
            node._on_cmd_stamped('robot1', data)                # the same command again
        if k == 150:                                            # answers no state: foreign
            node._on_cmd_stamped('robot1', command.encode(k * TAU_NS + 1, 0.0, 0.0, 0.0, 0.0,
                                                          0.0, 9.0 * robot.omega_max))
    entry = node.summary()['robots']['robot1']
    node.destroy_node()
    for timing in ('late_commands', 'max_command_delay'):   # the wall clock's, not a verdict
        entry.pop(timing)
    return entry, taken[0]


def test_the_checker_judges_commands_as_the_python_path(ctx, config):
    compiled_entry, taken = _checker_verdicts(ctx, config, True)
    python_entry, none = _checker_verdicts(ctx, config, False)
    assert taken > 150 and none == 0
    # equal, NaN too (the NaN command's peak)
    assert json.dumps(compiled_entry, sort_keys=True) == json.dumps(python_entry, sort_keys=True)
    assert python_entry['omega_violation_steps'] == 4                 # 3 over w_max, 1 NaN
    assert python_entry['wheel_saturation_steps'] == 4
    # the big-endian bytes read as garbage and refused, the NaN one refused by the robot
    assert python_entry['refused_commands'] == 2 and python_entry['non_finite_commands'] == 1
    assert python_entry['foreign_commands'] == 1 and python_entry['commands'] == 198


def test_the_compiled_paths_keep_the_gil():
    """A path that releases the GIL for its few microseconds may hand it to another thread,
    and the executor's thread then waits to have it back: one process per node ran lockstep
    about 20 % slower so."""
    from formation_control.core.control.safety import compiled_safety_filter
    from formation_control.core.hot_path.checker_path import judged_command
    from formation_control.core.hot_path.follower_path import realtime_odometry
    for path in (compiled(stamped_command), compiled(judged_command),
                 compiled(realtime_odometry), compiled_safety_filter()):
        assert not path.targetoptions.get('nogil', False), path
