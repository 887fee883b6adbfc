"""lockstep_clock: publishes /clock for the lockstep time mode.

Time advances from t_k to t_k+1 only when, for step k, the leader pose and every follower's
cmd_vel stamped t_k have arrived; so a run is the same on any load and equals the offline
simulator. A follower answers step k only once it holds its robot's odometry and the leader pose
of t_k, so its command says both were sent: the clock does not subscribe to the odometry as well
(five fewer deliveries a step for Example 2). The current tick is sent again when nothing moved
for ``nudge_period`` (wall seconds), which covers discovery at start and lost messages; every
node treats a repeated tick as a request to repeat its message for that step. Exits 0 after the
last step.
"""
from __future__ import annotations

from functools import partial
import time
from typing import Any, Dict, List, Optional, Set, Tuple

from geometry_msgs.msg import PoseStamped, TwistStamped
from rclpy.clock import Clock as RclClock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from formation_control.core.options.clock_options import ClockOptions
from formation_control.core.inputs.stamps import NS_PER_S
from formation_control.nodes.plumbing.cdr_readers import header_stamp
from formation_control.nodes.plumbing.cdr_writers import clock_bytes
from formation_control.nodes.plumbing.graph import missing_subscriptions, node_of
from formation_control.core.topics import LEADER_POSE_TOPIC
from formation_control.nodes.plumbing.messages import ns_to_step
from formation_control.nodes.plumbing.declared_options import scenario_and_options, scenario_of
from formation_control.nodes.plumbing.qos import LOCKSTEP_STATE_QOS
from formation_control.nodes.plumbing.runtime import run
from formation_control.core.topics import CLOCK_TOPIC


#: Wall seconds between two progress lines (``progress: t = ...``, what run_formation.sh shows).
PROGRESS_PERIOD = 2.0


class LockstepClock(Node):
    """Drives simulated time, one sample period at a time."""

    OPTIONS = ClockOptions

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('lockstep_clock', **kwargs)
        self.options = scenario_and_options(self, self.OPTIONS)
        self.nudge = self.options.now.nudge_period
        duration = self.options.now.run_duration
        self.wait_for_nodes = [n.strip('/') for n in self.options.now.wait_for_nodes]
        self.settle = self.options.now.start_delay
        self.start_timeout = self.options.now.start_timeout
        self.failed = ''
        self.scenario = scenario_of(self)
        self.tau_ns = int(round(self.scenario.controller.sample_time * NS_PER_S))
        horizon = duration if duration > 0 else self.scenario.duration
        self.steps = int(round(horizon * NS_PER_S / self.tau_ns))
        self.followers = self.scenario.follower_names
        self.expected = {('pose', 'leader')} | {('cmd', name) for name in self.followers}
        self.step = 0
        self.seen: Dict[int, Set[Any]] = {}
        self.started = False
        self.ready_since: Optional[float] = None
        self.done = False
        self.wall_start = 0.0
        self.cpu_start = 0.0          # this process's CPU time [s] at the first step
        self.last_progress = time.monotonic()
        self.last_report = time.monotonic()
        self.created = time.monotonic()

        self.clock_pub = self.create_publisher(Clock, CLOCK_TOPIC, LOCKSTEP_STATE_QOS)
        # raw: only the stamp is needed (nodes.plumbing.cdr_readers reads it without building
        # the message)
        self.create_subscription(PoseStamped, LEADER_POSE_TOPIC,
                                 partial(self._on_stamped, ('pose', 'leader')),
                                 LOCKSTEP_STATE_QOS, raw=True)
        for name in self.followers:
            self.create_subscription(TwistStamped, f'/{name}/cmd_vel',
                                     partial(self._on_stamped, ('cmd', name)),
                                     LOCKSTEP_STATE_QOS, raw=True)
        self.create_timer(self.nudge / 2.0, self._on_wall_timer,
                          clock=RclClock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f'lockstep: {self.steps} steps of {self.tau_ns / 1e9} s, waiting '
                               f'for the leader and {len(self.followers)} followers')

    def missing(self) -> List[str]:
        """What the graph still lacks before t = 0: the leader and one robot_sim per follower
        on /clock, a publisher on every state topic, every subscription of the graph, the
        nodes of ``wait_for_nodes`` listening (see ``missing_subscriptions``)."""
        out: List[str] = []
        clock_subs = {node_of(i) for i in self.get_subscriptions_info_by_topic(CLOCK_TOPIC)}
        for node in ['/virtual_leader'] + [f'/{n}/robot_sim' for n in self.followers]:
            if node not in clock_subs:
                out.append(f'{node} <- /clock')
        topics = [LEADER_POSE_TOPIC] + [f'/{n}/{t}' for n in self.followers
                                        for t in ('odom', 'cmd_vel')]
        out += [f'a publisher on {t}' for t in topics if self.count_publishers(t) < 1]
        return out + missing_subscriptions(self, self.followers, self.wait_for_nodes)

    def _subscribers_ready(self) -> bool:
        return not self.missing()

    def _tick(self) -> None:
        self.clock_pub.publish(clock_bytes(self.step * self.tau_ns))

    def _on_wall_timer(self) -> None:
        if self.done:
            return
        if not self.started:
            if self.ready_since is None:
                if not self._subscribers_ready():
                    waited = time.monotonic() - self.created
                    if self.start_timeout > 0 and waited > self.start_timeout:
                        missing = self.missing()
                        self.failed = (f'the graph did not complete within start_timeout = '
                                       f'{self.start_timeout:g} s; missing: '
                                       f'{", ".join(missing)}')
                        self.get_logger().error(self.failed)
                        self.done = True
                    return
                self.ready_since = time.monotonic()
            if time.monotonic() - self.ready_since < self.settle:
                return
            self.started = True
            self.wall_start = self.last_report = time.monotonic()
            self.cpu_start = time.process_time()
            self.get_logger().info('every node is up: starting at t = 0')
            self._tick()
            self.last_progress = time.monotonic()
            return
        if time.monotonic() - self.last_report >= PROGRESS_PERIOD:
            self.last_report = time.monotonic()
            self.get_logger().info(f'progress: t = {self.step * self.tau_ns / NS_PER_S:.2f} s '
                                   f'of {self.steps * self.tau_ns / NS_PER_S:g} s')
        if time.monotonic() - self.last_progress > self.nudge:
            missing = sorted(f'{kind} {name}' for kind, name in
                             self.expected - self.seen.get(self.step, set()))
            self.get_logger().debug(f'step {self.step}: still waiting for {", ".join(missing)}')
            self._tick()
            self.last_progress = time.monotonic()

    def _on_stamped(self, key: Tuple[str, str], data: bytes) -> None:
        """A state or command as CDR bytes: only its stamp counts."""
        self._report(header_stamp(data), key)

    def _report(self, stamp: int, key: Any) -> None:
        """``key`` (kind, robot) published its message of the step at ``stamp`` [ns]."""
        if stamp < 0:                   # unreadable
            return
        k = ns_to_step(stamp, self.tau_ns)
        if k < self.step or self.done:
            return
        self.seen.setdefault(k, set()).add(key)
        while not self.done and self.expected <= self.seen.get(self.step, set()):
            del self.seen[self.step]
            if self.step >= self.steps:
                self._finish()
                return
            self.step += 1
            self._tick()
            self.last_progress = time.monotonic()

    def _finish(self) -> None:
        self.done = True
        wall = time.monotonic() - self.wall_start
        sim = self.steps * self.tau_ns / NS_PER_S
        cpu = time.process_time() - self.cpu_start
        # the CPU of this process: every node of the run when they share it (one process)
        factor = sim / max(wall, 1e-9)
        self.get_logger().info(f'lockstep complete: {self.steps} steps, {sim:g} s simulated in '
                               f'{wall:.2f} s wall (real-time factor {factor:.2f}); this '
                               f'process used {cpu:.2f} s of CPU, '
                               f'{1e3 * cpu / max(self.steps, 1):.2f} ms a step')


def main(args: Optional[List[str]] = None) -> None:
    run(LockstepClock, args, until=lambda node: node.done,
        exit_code=lambda node: 1 if node.failed else 0)


if __name__ == '__main__':
    main()
