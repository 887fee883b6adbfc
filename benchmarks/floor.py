#!/usr/bin/env python3
"""The floor: what rclpy itself costs to carry the project's lockstep message pattern, with no
work in the callbacks, and the project's own figure as a ratio to it, measured in one run.

    python benchmarks/floor.py [--seconds S] [--followers N] [--skip-project]

The pattern is Example 2's (N = 5 followers), in one process, on rclpy's events executor, with
raw CDR bytes: per step of tau = 0.01 s, /clock; the leader's pose, odometry, command and TF;
each robot's odometry, TF, joint_states and wheel_commands; each follower's command (it answers
its robot's odometry once the leader pose of that step is in) -- 30 messages for N = 5. A
recorder-like and a checker-like subscriber on every topic only count. The clock ticks the next
step once every command of the step is in, as the lockstep clock does. The floor is the
real-time factor of that (simulated seconds per wall second); the project's figure is the
lockstep clock's own count of a one-process run of Example 2 (run_formation.sh
--single-process --lockstep), and its ratio to the floor is printed; so is the one-process-
per-node run's (run_formation.sh --lockstep) to the same floor. Not a test: figures.
"""
from __future__ import annotations

import argparse
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Callable, Dict, List

import rclpy
from geometry_msgs.msg import PoseStamped, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.experimental import EventsExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from tf2_msgs.msg import TFMessage  # noqa: E402

TAU_NS = 10_000_000


def _tf_bytes() -> bytes:
    """One transform, as a robot's odom -> base_link on /tf."""
    from geometry_msgs.msg import TransformStamped
    message = TFMessage()
    transform = TransformStamped()
    transform.header.frame_id, transform.child_frame_id = 'robot1/odom', 'robot1/base_link'
    message.transforms.append(transform)
    return bytes(serialize_message(message))


TF_BYTES = _tf_bytes()
QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)


def _stamped(cls: Any, step: int) -> bytes:
    msg = cls()
    stamp = msg.clock if cls is Clock else msg.header.stamp
    stamp.sec, stamp.nanosec = divmod(step * TAU_NS, 1_000_000_000)
    return bytes(serialize_message(msg))


class Pattern:
    """The nodes of the floor, all in one context; ``done`` once ``steps`` steps ran."""

    def __init__(self, context: Any, followers: int, steps: int, listeners: bool) -> None:
        self.steps, self.step, self.answers = steps, 0, 0
        self.expected = followers + 1                  # every follower's and the leader's cmd
        self.nodes: List[Any] = []
        self.counted = 0
        make = rclpy.create_node
        clock = make('floor_clock', context=context)
        self.clock_pub = clock.create_publisher(Clock, '/clock', QOS)
        leader = make('floor_leader', context=context)
        self.leader_pubs = [leader.create_publisher(t, n, QOS) for t, n in (
            (PoseStamped, '/formation/leader_pose'), (Odometry, '/formation/leader/odom'),
            (TwistStamped, '/formation/leader/cmd_vel'), (TFMessage, '/tf'))]
        leader.create_subscription(Clock, '/clock', self._leader_tick, QOS, raw=True)
        topics = ['/clock', '/formation/leader_pose', '/formation/leader/odom',
                  '/formation/leader/cmd_vel', '/tf']
        self.nodes += [clock, leader]
        for i in range(followers):
            name = f'robot{i + 1}'
            topics += [f'/{name}/{k}' for k in ('odom', 'cmd_vel', 'joint_states',
                                                'wheel_commands')]
            self._robot(context, name)
        if listeners:
            for role in ('recorder', 'checker'):
                node = make(f'floor_{role}', context=context)
                types = {'/clock': Clock, '/tf': TFMessage,
                         '/formation/leader_pose': PoseStamped}
                for topic in topics:
                    kind = types.get(topic) or (
                        Odometry if topic.endswith('odom') else TwistStamped
                        if topic.endswith('cmd_vel') else JointState)
                    node.create_subscription(kind, topic, self._count, QOS, raw=True)
                self.nodes.append(node)
        clock.create_subscription(TwistStamped, '/formation/leader/cmd_vel', self._answer,
                                  QOS, raw=True)

    def _robot(self, context: Any, name: str) -> None:
        sim = rclpy.create_node('robot_sim', namespace=name, context=context)
        pubs = [sim.create_publisher(t, f'/{name}/{k}', QOS) for t, k in (
            (Odometry, 'odom'), (JointState, 'joint_states'), (JointState, 'wheel_commands'))]
        tf = sim.create_publisher(TFMessage, '/tf', QOS)
        sim.create_subscription(Clock, '/clock', lambda _: self._robot_tick(pubs, tf), QOS,
                                raw=True)
        ctrl = rclpy.create_node('follower_controller', namespace=name, context=context)
        cmd = ctrl.create_publisher(TwistStamped, f'/{name}/cmd_vel', QOS)
        seen: Dict[str, int] = {'odom': -1, 'leader': -1}

        def answer(key: str) -> Callable[[bytes], None]:
            def callback(_: bytes) -> None:
                seen[key] = self.step
                if seen['odom'] == seen['leader'] == self.step:
                    cmd.publish(_stamped(TwistStamped, self.step))
            return callback
        ctrl.create_subscription(Odometry, f'/{name}/odom', answer('odom'), QOS, raw=True)
        ctrl.create_subscription(PoseStamped, '/formation/leader_pose', answer('leader'), QOS,
                                 raw=True)
        clock_node = self.nodes[0]
        clock_node.create_subscription(TwistStamped, f'/{name}/cmd_vel', self._answer, QOS,
                                       raw=True)
        self.nodes += [sim, ctrl]

    def _leader_tick(self, _: bytes) -> None:
        for pub, cls in zip(self.leader_pubs[:3], (PoseStamped, Odometry, TwistStamped)):
            pub.publish(_stamped(cls, self.step))
        self.leader_pubs[3].publish(TF_BYTES)

    def _robot_tick(self, pubs: List[Any], tf: Any) -> None:
        for pub, cls in zip(pubs, (Odometry, JointState, JointState)):
            pub.publish(_stamped(cls, self.step))
        tf.publish(TF_BYTES)

    def _count(self, _: bytes) -> None:
        self.counted += 1

    def _answer(self, _: bytes) -> None:
        self.answers += 1
        if self.answers == self.expected:
            self.answers = 0
            self.step += 1
            if self.step <= self.steps:
                self.tick()

    def tick(self) -> None:
        self.clock_pub.publish(_stamped(Clock, self.step))

    @property
    def done(self) -> bool:
        return self.step > self.steps


def floor_factor(seconds: float, followers: int, listeners: bool) -> float:
    """The pattern's real-time factor: simulated seconds per wall second."""
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=200 + followers % 20)
    pattern = Pattern(context, followers, int(round(seconds / (TAU_NS * 1e-9))), listeners)
    executor = EventsExecutor(context=context)
    for node in pattern.nodes:
        executor.add_node(node)
    time.sleep(1.0)                                      # discovery, in one process: matched
    for _ in range(20):
        executor.spin_once(timeout_sec=0.05)
    start = time.monotonic()
    pattern.tick()
    while not pattern.done and time.monotonic() - start < 600:
        executor.spin_once(timeout_sec=0.5)
    wall = time.monotonic() - start
    executor.shutdown()
    for node in pattern.nodes:
        node.destroy_node()
    rclpy.shutdown(context=context)
    return pattern.steps * TAU_NS * 1e-9 / wall


def project_factor(seconds: float, single: bool) -> float:
    """The lockstep clock's own real-time factor of an Example 2 run, recording: every node in
    one process (``single``) or one process per node."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / 'run'
        subprocess.run([str(ROOT / 'scripts' / 'run_formation.sh'),
                        str(ROOT / 'config' / 'example2_pentagon.yaml'), '--lockstep',
                        *(['--single-process'] if single else []), '--duration',
                        f'{seconds:g}', '--no-analyze', '--out', str(out)],
                       capture_output=True, text=True, timeout=900)
        log = out / 'logs' / ('formation.log' if single else 'lockstep_clock.log')
        found = re.search(r'real-time factor ([0-9.]+)', log.read_text())
        return float(found.group(1)) if found else float('nan')


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--seconds', type=float, default=20.0, help='simulated time [s]')
    parser.add_argument('--followers', type=int, default=5)
    parser.add_argument('--skip-project', action='store_true')
    args = parser.parse_args()
    floor = floor_factor(args.seconds, args.followers, listeners=True)
    bare = floor_factor(args.seconds, args.followers, listeners=False)
    print(f'floor, one process, {args.followers} followers, recorder- and checker-like '
          f'subscribers: real-time factor {floor:.2f}')
    print(f'floor, the same without the two subscribers: {bare:.2f}')
    if not args.skip_project:
        project = project_factor(args.seconds, single=True)
        print(f'project, one process (run_formation.sh --single-process --lockstep, '
              f'recording): real-time factor {project:.2f} = {project / floor:.2f} of the '
              'floor')
        per_node = project_factor(args.seconds, single=False)
        print(f'project, one process per node (run_formation.sh --lockstep, recording): '
              f'real-time factor {per_node:.2f} = {per_node / floor:.2f} of the one-process '
              'floor')
    return 0


if __name__ == '__main__':
    sys.exit(main())
