#!/usr/bin/env python3
"""Messages/s and MB/s the recorder sustains, against a bare counting subscriber (same run).

    python benchmarks/recorder_throughput.py [--seconds S] [--sizes 0 4096 65536]

For each payload size, a publisher in this process floods /robot1/odom (nav_msgs/Odometry) or,
for sizes > 0, /robot1/joint_states (sensor_msgs/JointState with that many bytes of
velocities) for S seconds as fast as rclpy can; first a bare subscriber process that only
counts the raw messages, then the recorder (zstd, 1 MiB chunks), each on its own DDS domain.
Prints received and written counts (they must be equal: nothing dropped), messages/s and MB/s
of CDR payload, and the recorder's rate as a fraction of the bare subscriber's.
"""
from __future__ import annotations

import argparse
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Tuple

import rclpy
from nav_msgs.msg import Odometry
from rclpy.context import Context
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

COUNTER = r'''
import signal, sys, rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
rclpy.init()
node = rclpy.create_node('counter')
count = [0, 0]
def on(data):
    count[0] += 1
    count[1] += len(data)
stop = []
signal.signal(signal.SIGINT, lambda *a: stop.append(1))
cls = JointState if sys.argv[1] == 'joint_states' else Odometry
node.create_subscription(cls, '/robot1/' + sys.argv[1], on, QoSProfile(
    depth=1000, reliability=ReliabilityPolicy.RELIABLE), raw=True)
while not stop:
    rclpy.spin_once(node, timeout_sec=0.1)
print(count[0], count[1], flush=True)
'''


def flood(domain: int, size: int, seconds: float, ready) -> Tuple[int, int, float]:
    """Publish for ``seconds`` once ``ready(pub)``; returns (messages, bytes, elapsed)."""
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain)
    node = rclpy.create_node('flood', context=ctx)
    if size > 0:
        msg = JointState()
        msg.velocity = [0.5] * (size // 8)
        topic, cls = '/robot1/joint_states', JointState
    else:
        msg = Odometry()
        topic, cls = '/robot1/odom', Odometry
    pub = node.create_publisher(cls, topic, QoSProfile(depth=1000,
                                                       reliability=ReliabilityPolicy.RELIABLE))
    data = serialize_message(msg)
    deadline = time.monotonic() + 30
    while not ready(pub) and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(0.5)
    sent = 0
    t0 = time.monotonic()
    while time.monotonic() - t0 < seconds:
        for _ in range(100):
            pub.publish(data)
        sent += 100
    elapsed = time.monotonic() - t0
    time.sleep(1.0)
    node.destroy_node()
    rclpy.shutdown(context=ctx)
    return sent, sent * len(data), elapsed


def run_case(kind: str, domain: int, size: int, seconds: float, tmp: Path) -> Tuple[int, ...]:
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    topic = 'joint_states' if size > 0 else 'odom'
    if kind == 'counter':
        proc = subprocess.Popen([sys.executable, '-c', COUNTER, topic], env=env,
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    else:
        proc = subprocess.Popen(['ros2', 'run', 'formation_control', 'recorder', '--ros-args',
                                 '-p', f'output:={tmp / f"bag_{size}"}'], env=env,
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    sent, nbytes, elapsed = flood(domain, size, seconds, lambda p: p.get_subscription_count())
    proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=60)
    if kind == 'counter':
        received = int(out.split()[0])
        written = received
    else:
        m = re.search(r'(\d+) messages written, (\d+) received', out)
        if not m:
            raise SystemExit(f'recorder output unexpected:\n{out}')
        written, received = int(m.group(1)), int(m.group(2))
    return sent, received, written, nbytes, elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--seconds', type=float, default=5.0)
    parser.add_argument('--sizes', type=int, nargs='+', default=[0, 4096, 65536],
                        help='payload bytes (0: Odometry, about 700 B)')
    args = parser.parse_args()
    domain = 200 + os.getpid() % 30
    print(f'{"payload":>10s} {"subscriber":>12s} {"sent":>8s} {"received":>9s} {"written":>8s} '
          f'{"msg/s":>9s} {"MB/s":>7s} {"vs bare":>8s}')
    with tempfile.TemporaryDirectory() as tmp:
        for size in args.sizes:
            base_rate = None
            for kind in ('counter', 'recorder'):
                sent, received, written, nbytes, elapsed = run_case(kind, domain, size,
                                                                    args.seconds, Path(tmp))
                rate = received / elapsed
                mbs = nbytes / sent * received / elapsed / 1e6
                base_rate = base_rate or rate
                label = f'{nbytes // sent} B'
                print(f'{label:>10s} {kind:>12s} {sent:8d} {received:9d} {written:8d} '
                      f'{rate:9.0f} {mbs:7.2f} {rate / base_rate:8.2f}')
                domain += 1


if __name__ == '__main__':
    main()
