"""A bag of an offline simulation, written as the nodes would publish it (no ROS graph)."""
from __future__ import annotations

import math
import subprocess
from pathlib import Path
from typing import Dict, List, Optional, Tuple

import numpy as np
from geometry_msgs.msg import PoseStamped, TwistStamped
from nav_msgs.msg import Odometry, Path as PathMsg
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from messages import stamp
from formation_control.bag.writer import BagWriter, run_custom_data
from formation_control.core.config.parser import read_params_file
from formation_control.core.config.scenario import Scenario
from formation_control.core.simulation.simulator import COLUMNS, simulate
from formation_control.core.reference.factory import make_trajectory

LEADER_TOPIC = '/formation/leader'


def simulated_bag(path: Path, scenario: Scenario, duration: float,
                  config: Optional[Path] = None, run: str = '',
                  every: int = 1, shift: Optional[Tuple[str, float, float]] = None,
                  wheels: bool = True) -> Path:
    """Write ``duration`` s of the offline simulation of ``scenario`` as a bag at ``path``:
    odometry, cmd_vel, joint_states (applied) and wheel_commands of every robot, the reference
    path, and (with ``config``) the config recorded with the run, and ``run`` as its
    description. Every ``every``-th step is written. ``shift = (robot, t, dx)`` moves that
    robot's recorded x by dx [m] from t [s] on (a run that left the formation). ``wheels``
    False: no joint_states and wheel_commands (a bag of another robot stack)."""
    result = simulate(scenario, duration=duration)
    custom: Dict[str, str] = {}
    if config is not None:
        custom = run_custom_data(read_params_file(config), run, 'header')
    writer = BagWriter(path, compression='none', chunk_size=1 << 20, custom_data=custom)
    robot = scenario.robot
    topics = {}
    for i, name in enumerate(result.names):
        base = LEADER_TOPIC if i == 0 else f'/{name}'
        topics[name] = base
        writer.add_topic(f'{base}/odom', 'nav_msgs/msg/Odometry')
        writer.add_topic(f'{base}/cmd_vel', 'geometry_msgs/msg/TwistStamped')
        if i and wheels:
            writer.add_topic(f'{base}/joint_states', 'sensor_msgs/msg/JointState')
            writer.add_topic(f'{base}/wheel_commands', 'sensor_msgs/msg/JointState')
    writer.add_topic('/formation/reference_path', 'nav_msgs/msg/Path')
    traj = make_trajectory(scenario.trajectory)
    ts = np.linspace(0.0, traj.period, 200)
    xs, ys = traj.position(ts)
    ref = PathMsg()
    stamp(ref, 0)
    for x, y in zip(xs, ys):
        pose = PoseStamped()
        pose.pose.position.x, pose.pose.position.y = float(x), float(y)
        ref.poses.append(pose)
    writer.write('/formation/reference_path', 0, serialize_message(ref))
    col = {c: COLUMNS.index(c) for c in COLUMNS}
    for k in range(0, len(result.t), every):
        ns = int(round(result.t[k] * 1e9))
        for i, name in enumerate(result.names):
            row = result.history[k, i]
            odom = Odometry()
            stamp(odom, ns)
            moved = shift is not None and name == shift[0] and result.t[k] >= shift[1]
            odom.pose.pose.position.x = float(row[col['x']]) + (shift[2] if moved else 0.0)
            odom.pose.pose.position.y = float(row[col['y']])
            odom.pose.pose.orientation.z = math.sin(row[col['theta']] / 2)
            odom.pose.pose.orientation.w = math.cos(row[col['theta']] / 2)
            odom.twist.twist.linear.x = float(row[col['v']])
            odom.twist.twist.angular.z = float(row[col['omega']])
            writer.write(f'{topics[name]}/odom', ns, serialize_message(odom))
            cmd = TwistStamped()
            stamp(cmd, ns)
            cmd.twist.linear.x = float(row[col['v_cmd']])
            cmd.twist.angular.z = float(row[col['omega_cmd']])
            writer.write(f'{topics[name]}/cmd_vel', ns, serialize_message(cmd))
            if i == 0 or not wheels:
                continue
            half = 0.5 * robot.wheel_base * float(row[col['omega']])
            applied = ((float(row[col['v']]) + half) / robot.wheel_radius,
                       (float(row[col['v']]) - half) / robot.wheel_radius)
            asked = (float(row[col['wheel_right']]), float(row[col['wheel_left']]))
            for kind, (right, left) in (('joint_states', applied), ('wheel_commands', asked)):
                js = JointState()
                stamp(js, ns)
                js.name = ['wheel_left_joint', 'wheel_right_joint']
                js.velocity = [left, right]
                writer.write(f'{topics[name]}/{kind}', ns, serialize_message(js))
    writer.close()
    return path


def command_cdr(t_ns: int, omega: float) -> bytes:
    """A TwistStamped command stamped ``t_ns`` [ns] turning at ``omega`` [rad/s], as CDR.
    Its padding is zero (rclpy leaves the bytes after the frame id as they were in memory,
    which made every bag of these differ from process to process)."""
    msg = TwistStamped()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
    msg.twist.angular.z = omega
    data = bytearray(serialize_message(msg))
    data[17:20] = bytes(3)            # after the empty frame id (its length 1 and its NUL)
    return bytes(data)


def small_command_bag(path: Path, n: int = 3000) -> BagWriter:
    """A bag of ``n`` commands on /r1/cmd_vel every 10 ms, zstd in 4 kB chunks."""
    writer = BagWriter(path, compression='zstd', chunk_size=4096)
    writer.add_topic('/r1/cmd_vel', 'geometry_msgs/msg/TwistStamped')
    for k in range(n):
        writer.write('/r1/cmd_vel', k * 10_000_000, command_cdr(k * 10_000_000, 0.001 * k))
    writer.close()
    return writer


def run_in_process(tool, *args):
    """``tool``'s main() in this process (as its console script runs it): a CompletedProcess
    with its exit status, stdout and stderr."""
    import contextlib
    import importlib
    import io
    module = importlib.import_module(f'formation_control.cli.{tool}')
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = module.main([str(a) for a in args])
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    return subprocess.CompletedProcess([tool, *args], code, out.getvalue(), err.getvalue())


def topic_sequences(bag: Path) -> Dict[str, List[Tuple[int, bytes]]]:
    """Every topic's (log time [ns], CDR bytes) in the order of a bag's MCAP files, a message
    equal to the one before it on its topic left out: a lockstep tick re-sent on a busy machine
    repeats its step's messages, as many times as the machine was slow."""
    from mcap.reader import make_reader
    out: Dict[str, List[Tuple[int, bytes]]] = {}
    for path in sorted(Path(bag).glob('*.mcap')):
        with path.open('rb') as handle:
            for _, channel, message in make_reader(handle).iter_messages(log_time_order=False):
                sequence = out.setdefault(channel.topic, [])
                entry = (message.log_time, message.data)
                if not sequence or sequence[-1] != entry:
                    sequence.append(entry)
    return out
