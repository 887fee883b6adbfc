#!/usr/bin/env python3
"""What one hot callback costs, in microseconds, against what rclpy itself costs to publish its
output: the follower's odometry and leader pose, robot_sim's command and /clock tick (lockstep)
and its timer (realtime), driven directly with CDR bytes, in one process, no executor; and, with
nothing to compare to (the floor's subscribers only count), the checker's callbacks and the
recorder's bag writer for one step of Example 2.

    python benchmarks/callback_cost.py [--steps N] [--repeat R]

The nodes are the real ones (Example 2, robot1) on a private context and a domain of their own;
each callback gets the bytes its subscription would get, so every check, the controller and
the encoding run as in a run, and its output is published for real (no subscriber). The floor
of a callback is ``Publisher.publish`` of the bytes it publishes, timed in the same run: what a
callback with no work of its own would cost. Printed per callback: the median over R repeats
of N calls, and its ratio to the floor. Not a test: figures.
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path
from typing import Callable, Dict, List

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import rclpy  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from formation_control.core.config.parser import read_params_file  # noqa: E402
try:
    from formation_control.core.hot_path.compiled import wait_loaded
except ImportError:             # a checkout before the compiled paths (to compare)
    def wait_loaded(timeout: float) -> bool:
        return True
from formation_control.nodes.plumbing.cdr_writers import (  # noqa: E402
    clock_bytes, OdometryWriter, PoseStampedWriter, TwistStampedWriter)

TAU_NS = 10_000_000
CONFIG = ROOT / 'config' / 'example2_pentagon.yaml'


def _overrides(**extra: object) -> List[Parameter]:
    flat: Dict[str, object] = dict(read_params_file(CONFIG))
    flat.update({k.replace('__', '.'): v for k, v in extra.items()})
    return [Parameter(name, value=value) for name, value in flat.items()]


def _timed(calls: Callable[[int], None], steps: int) -> float:
    """Microseconds per call of ``calls(k)`` for k in 1..steps."""
    start = time.perf_counter_ns()
    for k in range(1, steps + 1):
        calls(k)
    return (time.perf_counter_ns() - start) / steps / 1000.0


def measure(steps: int, mode: str) -> Dict[str, float]:
    """One repeat: microseconds per call of every callback of ``mode``, and the floors."""
    from formation_control.nodes.follower.follower_controller import FollowerController
    from formation_control.nodes.robot_sim.robot_sim import RobotSim
    context = Context()
    rclpy.init(context=context, domain_id=180 + os.getpid() % 40)
    figures: Dict[str, float] = {}
    try:
        common = dict(time_mode=mode, robot_name='robot1', use_sim_time=mode == 'lockstep')
        follower = FollowerController(context=context, namespace='robot1',
                                      parameter_overrides=_overrides(**common))
        robot = RobotSim(context=context, namespace='robot1',
                         parameter_overrides=_overrides(**common))
        wait_loaded(300)                          # the compiled paths, loaded in the background
        odom = OdometryWriter('robot1/odom', 'robot1/base_link')
        leader = PoseStampedWriter('world')
        cmd = TwistStampedWriter('robot1/base_link')
        x0, y0 = robot.x, robot.y

        def odom_at(k: int) -> bytes:
            return odom.encode(k * TAU_NS, x0 + 1e-4 * k, y0, 0.0, 0.0, 0.0, 0.0, 1.0,
                               0.01, 0.0, 0.0, 0.0, 0.0, 0.0)

        def leader_at(k: int) -> bytes:
            return leader.encode(k * TAU_NS, 1e-4 * k, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)

        odoms = [odom_at(k) for k in range(steps + 2)]
        leaders = [leader_at(k) for k in range(steps + 2)]
        publish_cmd = follower.cmd_pub.publish
        publish_odom = robot.outputs.odom_pub.publish
        sample_cmd = cmd.encode(TAU_NS, 0.1, 0.0, 0.0, 0.0, 0.0, 0.2)

        def follower_step(k: int) -> None:
            follower.on_leader_pose(leaders[k])
            follower._on_odom(odoms[k])

        figures['follower: leader pose + odometry'] = _timed(follower_step, steps)
        figures['floor: publish cmd_vel'] = _timed(lambda k: publish_cmd(sample_cmd), steps)
        if mode == 'lockstep':
            def robot_step(k: int) -> None:
                robot._on_cmd_stamped(cmd.encode((k - 1) * TAU_NS, 0.1, 0.0, 0.0, 0.0, 0.0,
                                                 0.2))
                robot._on_clock(clock_bytes(k * TAU_NS))
            robot._on_clock(clock_bytes(0))
            figures['robot_sim: command + clock tick'] = _timed(robot_step, steps)
        else:
            def robot_step(k: int) -> None:
                robot._on_cmd_stamped(cmd.encode(robot.outputs.last_stamp, 0.1, 0.0, 0.0, 0.0,
                                                 0.0, 0.2))
                robot._on_timer()
            robot._on_timer()
            figures['robot_sim: command + timer'] = _timed(robot_step, steps)
        sample_odom = odoms[1]
        tf = robot.outputs.tf_writer.encode(TAU_NS, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)
        joints = robot.outputs.joint_writer.encode(TAU_NS, (0.0, 0.0), (0.0, 0.0))
        wheels = robot.outputs.wheel_cmd_writer.encode(TAU_NS, (), (0.0, 0.0))
        out = robot.outputs

        def robot_floor(k: int) -> None:
            publish_odom(sample_odom)
            out.tf_pub.publish(tf)
            out.joint_pub.publish(joints)
            out.wheel_cmd_pub.publish(wheels)
        figures['floor: publish odom, tf, joint_states, wheel_commands'] = _timed(
            robot_floor, steps)
        follower.destroy_node()
        robot.destroy_node()
        figures.update(measure_checker(context, steps, mode))
    finally:
        rclpy.try_shutdown(context=context)
    figures.update(measure_bag(steps))
    return figures


def measure_checker(context: Context, steps: int, mode: str) -> Dict[str, float]:
    """The checker's callbacks for one step of Example 2: the leader's and every follower's
    odometry and command (12 messages; its markers every markers_every-th step)."""
    from formation_control.nodes.checker.checker import Checker
    checker = Checker(context=context, parameter_overrides=_overrides(
        time_mode=mode, use_sim_time=mode == 'lockstep'))
    wait_loaded(300)
    names = ('leader',) + checker.scenario.follower_names
    odometry = {name: OdometryWriter(f'{name}/odom', f'{name}/base_link') for name in names}
    command = TwistStampedWriter('base_link')
    start = {name: (1.5 * i, -1.0) for i, name in enumerate(names)}
    messages = []
    for k in range(steps + 1):
        messages.append([(name, odometry[name].encode(
            k * TAU_NS, start[name][0] + 1e-4 * k, start[name][1], 0.0, 0.0, 0.0, 0.0, 1.0,
            0.01, 0.0, 0.0, 0.0, 0.0, 0.0), command.encode(k * TAU_NS, 0.01, 0.0, 0.0, 0.0,
                                                           0.0, 0.2)) for name in names])

    def checker_step(k: int) -> None:
        for name, state, cmd in messages[k]:
            checker._on_odom(name, state)
        for name, state, cmd in messages[k]:
            checker._on_cmd_stamped(name, cmd)
    figures = {'checker: one step, 6 odometry + 6 commands': _timed(checker_step, steps)}
    checker.destroy_node()
    return figures


def measure_bag(steps: int) -> Dict[str, float]:
    """The recorder's bag writer: a lockstep step of Example 2 (31 messages of its sizes)."""
    import tempfile
    from formation_control.bag.writer import BagWriter
    with tempfile.TemporaryDirectory() as tmp:
        bag = BagWriter(Path(tmp) / 'bag')
        topics = [(f'/t{i}', 'nav_msgs/msg/Odometry', 724) for i in range(12)] + [
            (f'/c{i}', 'geometry_msgs/msg/TwistStamped', 76) for i in range(12)] + [
            (f'/j{i}', 'sensor_msgs/msg/JointState', 120) for i in range(7)]
        for name, msgtype, _ in topics:
            bag.add_topic(name, msgtype)
        payload = {size: bytes(size) for _, _, size in topics}

        def bag_step(k: int) -> None:
            for name, _, size in topics:
                bag.write(name, k * TAU_NS, payload[size])
        figures = {'bag writer: one step, 31 messages': _timed(bag_step, steps)}
        bag.close()
    return figures


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--steps', type=int, default=5000)
    parser.add_argument('--repeat', type=int, default=5)
    args = parser.parse_args()
    for mode in ('lockstep', 'realtime'):
        runs: Dict[str, List[float]] = {}
        for _ in range(args.repeat):
            for name, value in measure(args.steps, mode).items():
                runs.setdefault(name, []).append(value)
        medians = {name: statistics.median(values) for name, values in runs.items()}
        print(f'{mode}: us per call, median of {args.repeat} x {args.steps} calls')
        floors = [v for name, v in medians.items() if name.startswith('floor')]
        for name, value in medians.items():
            if name.startswith(('floor', 'checker', 'bag')):
                print(f'  {name:55s} {value:7.2f}')
            else:
                floor = floors[0] if name.startswith('follower') else floors[1]
                print(f'  {name:55s} {value:7.2f}  ({value / floor:.1f} x its floor, '
                      f'{value - floor:.1f} us of its own)')


if __name__ == '__main__':
    main()
