"""domain_probe: who is on a ROS domain (what the run scripts isolate a run with).

``python -m formation_control.cli.domain_probe DOMAIN [--seconds S] [--any]`` joins DOMAIN for
S seconds (default 1.0, long enough for discovery on one host; longer in proportion to the
load average per core, up to 4 times, on a busy machine) and prints, on one line, the nodes
of a formation it found there (a virtual_leader, lockstep_clock, checker, recorder, formation,
robot_sim or follower_controller node, or any node publishing /formation/leader_pose), or with
``--any`` every node. Exit status 0 when there
is none, 3 when there is, 2 on a bad argument.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from typing import List, Optional, Tuple

import rclpy
from rclpy.context import Context
from formation_control.core.topics import LEADER_POSE_TOPIC

#: Node names that only a formation of this package uses.
LEADER_POSE = LEADER_POSE_TOPIC
FORMATION_NODES = ('virtual_leader', 'lockstep_clock', 'checker', 'recorder', 'formation',
                   'robot_sim', 'follower_controller')


def nodes_on(domain: int, seconds: float,
             stop_early: bool = False) -> Tuple[List[str], List[str]]:
    """Fully qualified names of the nodes discovered on ``domain`` within ``seconds``, and of
    those publishing a leader pose (a formation's, whatever the node is called)."""
    context = Context()
    rclpy.init(args=['domain_probe', '--ros-args', '--log-level', 'fatal'], context=context,
               domain_id=domain)
    try:
        node = rclpy.create_node('formation_control_domain_probe', context=context,
                                 start_parameter_services=False,
                                 enable_rosout=False)
        deadline = time.monotonic() + seconds * load_factor()
        found: List[str] = []
        while time.monotonic() < deadline:
            time.sleep(0.1)
            found = sorted(f'{ns.rstrip("/")}/{name}'
                           for name, ns in node.get_node_names_and_namespaces()
                           if name != 'formation_control_domain_probe')
            if stop_early and any(n.rsplit('/', 1)[-1] in FORMATION_NODES for n in found):
                break                     # a formation is there: no need to listen longer
        leaders = sorted(f'{i.node_namespace.rstrip("/")}/{i.node_name} (publishes '
                         f'{LEADER_POSE})' for i in node.get_publishers_info_by_topic(LEADER_POSE))
        node.destroy_node()
        return found, leaders
    finally:
        rclpy.try_shutdown(context=context)


#: The longest a loaded machine stretches the probe's listening [times ``--seconds``].
MAX_LOAD_FACTOR = 4.0


def load_factor() -> float:
    """How much longer discovery takes on this machine now: the 1-minute load average per
    core, at least 1, at most MAX_LOAD_FACTOR (beside two busy processes on 2 cores a formation
    went unseen in 2 s and a second one started on its domain)."""
    try:
        load = os.getloadavg()[0]
        cores = len(os.sched_getaffinity(0))
    except (OSError, AttributeError):
        return 1.0
    return min(MAX_LOAD_FACTOR, max(1.0, load / max(cores, 1)))


def main(argv: Optional[List[str]] = None) -> int:
    parser = argparse.ArgumentParser(prog='domain_probe', description=__doc__.split('\n\n')[0])
    parser.add_argument('domain', type=int, help='ROS_DOMAIN_ID to look at (0..232)')
    parser.add_argument('--seconds', type=float, default=1.0, help='how long to listen [s]')
    parser.add_argument('--any', action='store_true', help='report every node, not only a '
                        "formation's")
    args = parser.parse_args(argv)
    if not 0 <= args.domain <= 232:
        print(f'domain_probe: domain {args.domain}: must be in 0..232', file=sys.stderr)
        return 2
    found, leaders = nodes_on(args.domain, args.seconds, stop_early=not args.any)
    if not args.any:
        found = [n for n in found if n.rsplit('/', 1)[-1] in FORMATION_NODES] + leaders
    if found:
        print(', '.join(found))
        return 3
    return 0


if __name__ == '__main__':
    sys.exit(main())
