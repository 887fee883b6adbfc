#!/usr/bin/env python3
"""The floor: what rclpy itself costs to carry the project's message pattern, with no work in
the callbacks, per layout; and the project's own figures as ratios to it, measured in one run.

    python benchmarks/floor.py [--seconds S] [--followers N] [--repeat R] [--skip-project]
                               [--layouts L ...] [--compare CHECKOUT] [--pipelined]
                               [--realtime-followers M] [--tf-every K]
                               [--monitoring on|off|both]

The pattern is Example 2's (N = 5 followers) on rclpy's events executor with raw CDR bytes
(built once; only the stamp is written per message): per step of tau = 0.01 s, /clock; the
leader's pose, odometry, command and TF; each robot's odometry, TF, joint_states and
wheel_commands; each follower's command (sent once its robot's odometry and the leader pose of
that step are in) -- 30 messages for N = 5. Subscribers per topic as the project has them: a
recorder-like one on every topic, a checker-like one on every odometry and command, each robot
on its command, one time source per process on /clock; they only count. The clock ticks the
next step once the leader pose and every command of the step are in, as the lockstep clock
does, and every node reads the stamps it gets. Layouts as the project's: every node in one
process; one process per node (2N + 4 processes); a ground station (clock, leader, recorder,
checker) with the robots in 2 processes. The floor is the real-time factor of that (simulated
seconds per wall second). --pipelined: the floors also with robots that step on their own
command and a leader one step ahead (two hops a step instead of three).

Realtime (--realtime-followers M): M followers on 100 Hz wall-clock timers in one robot process
(each robot's odometry every step, its TF every K-th, its wheel topics every 10th beyond 10
followers, and its command taken as it comes, as robot_sim; its controller answers every
odometry with a command) and a ground station (the leader at 100 Hz and the two counting
subscribers); the floor is each robot's odometry rate, printed with each process's CPU.
Realtime, the project's odometry and command publishers offer a DDS deadline (0.5 s) and an
automatic liveliness lease (1 s) and the checker requests them (its default; -p
qos_deadline:=0.0 -p qos_liveliness_lease:=0.0 turns them off): Fast DDS then asserts
liveliness and restarts a deadline timer on every write and every receipt. --monitoring on /
off / both: the floor with them, without them, or both (default).

Every project figure is the same layout run by run_formation.sh (recording), printed with its
ratio to the floor of its layout and to the one-process floor, and with the CPU the whole run
took (every process, start-up included) per simulated second: less noisy than the wall clock
on a shared machine. With --repeat R every figure is measured R times, interleaved, and the
median printed. Not a test: figures.
"""
from __future__ import annotations

import argparse
import os
import re
import resource
import signal
import statistics
import struct
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Sequence, Set, Tuple

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

TAU_NS = 10_000_000
#: lockstep layouts: name -> how the floor's roles and the project's nodes are grouped
LAYOUTS = ('one process', 'process per node', 'ground station + 2 robot processes')
DOMAIN = [150]
#: (checkout, layout) -> CPU seconds of each project run per simulated second
CPU: Dict[Tuple[str, str], List[float]] = {}
#: the domain locks this process holds, until it ends: another benchmark or formation_control
#: run on the machine leaves those domains alone (formation_control.runs.domain_lease)
HELD: List[Any] = []
#: the --layouts names
SHORT = dict(zip(('one', 'per-node', 'station'), LAYOUTS))


def next_domain(hold: bool = True) -> int:
    """The next ROS domain after the last one used that no formation_control run or benchmark
    holds (1..232, 0 left to the user); ``hold``: keep its lock while this process lives
    (False: for a run_formation.sh run, which takes the lease itself)."""
    from formation_control.runs.domain_lease import LOCK_DIR, lock_domain
    LOCK_DIR.mkdir(parents=True, exist_ok=True)
    for _ in range(232):
        DOMAIN[0] = DOMAIN[0] % 232 + 1
        handle = lock_domain(LOCK_DIR, DOMAIN[0])
        if handle is not None:
            if hold:
                HELD.append(handle)
            else:
                handle.close()
            return DOMAIN[0]
    raise SystemExit('floor: every ROS domain is held by another run')


def _bytes(cls: Any, frame: str = '', child: str = '') -> bytes:
    """A default message of ``cls`` as CDR, with frame ids of the project's length."""
    from rclpy.serialization import serialize_message
    from tf2_msgs.msg import TFMessage
    msg = cls()
    if cls is TFMessage:
        from geometry_msgs.msg import TransformStamped
        transform = TransformStamped()
        transform.header.frame_id, transform.child_frame_id = frame, child
        msg.transforms.append(transform)
    elif hasattr(msg, 'header'):
        msg.header.frame_id = frame
        if hasattr(msg, 'child_frame_id'):
            msg.child_frame_id = child
    return bytes(serialize_message(msg))


STAMP = struct.Struct('<iI')


def stamped(template: bytes, step: int) -> bytes:
    """``template`` with the stamp of ``step`` (at byte 4 in every stamped message here; the
    TF messages are sent as they are)."""
    out = bytearray(template)
    STAMP.pack_into(out, 4, *divmod(step * TAU_NS, 1_000_000_000))
    return bytes(out)


def step_of(data: bytes) -> int:
    """The step of a message's stamp (byte 4: every message this pattern sends there)."""
    sec, nanosec = STAMP.unpack_from(data, 4)
    return int((sec * 1_000_000_000 + nanosec) // TAU_NS)


def roles_of(layout: str, followers: int) -> List[List[str]]:
    """The processes of ``layout``, each a list of roles: clock, leader, recorder, checker,
    sim:NAME, ctrl:NAME."""
    names = [f'robot{i + 1}' for i in range(followers)]
    robots = [[f'sim:{n}', f'ctrl:{n}'] for n in names]
    station = ['clock', 'leader', 'recorder', 'checker']
    if layout == 'one process':
        return [station + [r for pair in robots for r in pair]]
    if layout == 'process per node':
        return [[r] for r in station] + [[r] for pair in robots for r in pair]
    groups: List[List[str]] = [[], []]
    for i, pair in enumerate(robots):
        groups[i % 2] += pair
    return [station] + [g for g in groups if g]


class Pattern:
    """The roles of the floor that run in this process, on one context."""

    def __init__(self, context: Any, roles: Sequence[str], followers: int, steps: int,
                 realtime: bool = False, pipelined: bool = False, tf_every: int = 1,
                 monitoring: bool = False, leader_subscribers: int = 0) -> None:
        import rclpy
        from geometry_msgs.msg import PoseStamped, TwistStamped
        from nav_msgs.msg import Odometry
        from rclpy.duration import Duration
        from rclpy.qos import LivelinessPolicy, QoSProfile, ReliabilityPolicy
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import JointState
        from tf2_msgs.msg import TFMessage
        self.rclpy, self.context = rclpy, context
        self.qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        self.control_qos = QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT) \
            if realtime else self.qos
        #: the project's realtime monitoring QoS (``qos_deadline`` 0.5 s, ``qos_liveliness_lease``
        #: 1 s): offered by every odometry and command publisher, requested by the checker
        self.monitored = self.qos
        if monitoring:
            self.monitored = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                                        deadline=Duration(nanoseconds=500_000_000),
                                        liveliness=LivelinessPolicy.AUTOMATIC,
                                        liveliness_lease_duration=Duration(seconds=1))
        self.types = {'clock': Clock, 'pose': PoseStamped, 'odom': Odometry,
                      'twist': TwistStamped, 'joints': JointState, 'tf': TFMessage}
        self.templates = {
            'clock': _bytes(Clock), 'pose': _bytes(PoseStamped, 'world'),
            'odom': _bytes(Odometry, 'robot1/odom', 'robot1/base_link'),
            'twist': _bytes(TwistStamped, 'robot1/base_link'),
            'joints': _bytes(JointState, 'robot1/base_link'),
            'tf': _bytes(TFMessage, 'robot1/odom', 'robot1/base_link')}
        self.followers = [f'robot{i + 1}' for i in range(followers)]
        self.steps, self.step, self.realtime = steps, 0, realtime
        #: the step contract: robots step on their own command, the leader one step ahead
        self.pipelined = pipelined
        self.tf_every = tf_every                 # each robot's TF every this many steps
        self.answered: Dict[int, Set[str]] = {}
        self.counted = 0
        self.published: Dict[str, int] = {}
        self.nodes: List[Any] = []
        self.clock_pub: Any = None
        self.finished = 0.0
        #: the followers' callbacks of the leader pose, and the first follower's node
        self.leader_takers: List[Callable[[bytes], None]] = []
        self.leader_node: Any = None
        #: leader pose subscriptions the graph must show before t = 0 (the clock's, and one
        #: per process of followers)
        self.leader_subscribers = leader_subscribers
        self.roles = list(roles)
        for role in roles:
            kind, _, name = role.partition(':')
            getattr(self, f'_make_{kind}')(name)
        if self.leader_takers:
            self._share_leader_pose()
        if not realtime:        # the process's one time source follows /clock (use_sim_time)
            self._sub(self._node('floor_time_source'), 'clock', '/clock', self._count)

    def _node(self, name: str, namespace: str = '') -> Any:
        node = self.rclpy.create_node(name, namespace=namespace, context=self.context)
        self.nodes.append(node)
        return node

    def _pub(self, node: Any, kind: str, topic: str) -> Any:
        qos = self.monitored if topic.endswith(('/odom', '/cmd_vel')) else self.qos
        return node.create_publisher(self.types[kind], topic, qos)

    def _sub(self, node: Any, kind: str, topic: str, callback: Callable[[bytes], None],
             qos: Any = None) -> None:
        node.create_subscription(self.types[kind], topic, callback, qos or self.qos, raw=True)

    def topics(self) -> Dict[str, str]:
        """Every topic of the pattern and its kind."""
        out = {'/clock': 'clock', '/formation/leader_pose': 'pose',
               '/formation/leader/odom': 'odom', '/formation/leader/cmd_vel': 'twist',
               '/tf': 'tf'}
        for n in self.followers:
            out.update({f'/{n}/odom': 'odom', f'/{n}/cmd_vel': 'twist',
                        f'/{n}/joint_states': 'joints', f'/{n}/wheel_commands': 'joints'})
        return out

    # --- the roles -------------------------------------------------------------------------
    def _make_clock(self, _: str) -> None:
        node = self._node('floor_clock')
        self.clock_pub = self._pub(node, 'clock', '/clock')
        self._sub(node, 'pose', '/formation/leader_pose', self._answer_of('leader'))
        for topic in [f'/{n}/cmd_vel' for n in self.followers]:
            self._sub(node, 'twist', topic, self._answer_of(topic))

    def _make_leader(self, _: str) -> None:
        node = self._node('floor_leader')
        pubs = [(self._pub(node, kind, topic), self.templates[kind]) for kind, topic in (
            ('pose', '/formation/leader_pose'), ('odom', '/formation/leader/odom'),
            ('twist', '/formation/leader/cmd_vel'))]
        tf = self._pub(node, 'tf', '/tf')

        def tick(step: int) -> None:
            for pub, template in pubs:
                pub.publish(stamped(template, step))
            tf.publish(self.templates['tf'])
        if self.realtime:
            self._every_tau(node, tick)
        elif self.pipelined:
            def ahead(data: bytes) -> None:
                k = step_of(data)
                if k == 0:
                    tick(0)
                tick(k + 1)
            self._sub(node, 'clock', '/clock', ahead)
        else:
            self._sub(node, 'clock', '/clock', lambda data: tick(step_of(data)))

    @staticmethod
    def _every_tau(node: Any, tick: Callable[[int], None]) -> None:
        """realtime: ``tick(1)``, ``tick(2)``, ... on a wall-clock timer of period tau."""
        counter = [0]

        def on_timer() -> None:
            counter[0] += 1
            tick(counter[0])
        node.create_timer(TAU_NS * 1e-9, on_timer)

    def _make_sim(self, name: str) -> None:
        node = self._node('robot_sim', name)
        odom = self._pub(node, 'odom', f'/{name}/odom')
        joints = [self._pub(node, 'joints', f'/{name}/{k}')
                  for k in ('joint_states', 'wheel_commands')]
        tf = self._pub(node, 'tf', '/tf')
        every = 10 if self.realtime and len(self.followers) > 10 else 1
        tf_every = self.tf_every
        self.published[name] = 0
        odom_t, joint_t, tf_t = (self.templates[k] for k in ('odom', 'joints', 'tf'))

        def tick(step: int) -> None:
            odom.publish(stamped(odom_t, step))
            if step % tf_every == 0:
                tf.publish(tf_t)
            if step % every == 0:
                for pub in joints:
                    pub.publish(stamped(joint_t, step))
            self.published[name] += 1
        if self.realtime:
            self._every_tau(node, tick)
            # robot_sim takes its command as it comes and steps on its own timer
            self._sub(node, 'twist', f'/{name}/cmd_vel', self._count, self.control_qos)
        elif self.pipelined:
            def start(data: bytes) -> None:
                if step_of(data) == 0:
                    tick(0)
            self._sub(node, 'clock', '/clock', start)
            self._sub(node, 'twist', f'/{name}/cmd_vel', lambda data: tick(step_of(data) + 1))
        else:
            self._sub(node, 'clock', '/clock', lambda data: tick(step_of(data)))
            self._sub(node, 'twist', f'/{name}/cmd_vel', self._count)   # held for the next

    def _make_ctrl(self, name: str) -> None:
        node = self._node('follower_controller', name)
        cmd = self._pub(node, 'twist', f'/{name}/cmd_vel')
        seen = {'odom': -1, 'leader': -1}
        leader_steps: Set[int] = set()
        template = self.templates['twist']

        def answer(key: str) -> Callable[[bytes], None]:
            def callback(data: bytes) -> None:
                k = step_of(data)
                seen[key] = k
                if self.realtime:
                    if key == 'odom' and seen['leader'] >= 0:
                        cmd.publish(stamped(template, k))
                elif self.pipelined:        # the leader's poses come a step ahead: kept
                    if key == 'leader':
                        leader_steps.add(k)
                    if seen['odom'] in leader_steps and (key == 'odom' or k == seen['odom']):
                        leader_steps.discard(seen['odom'])
                        cmd.publish(stamped(template, seen['odom']))
                elif seen['odom'] == seen['leader'] == k:
                    cmd.publish(stamped(template, k))
            return callback
        self._sub(node, 'odom', f'/{name}/odom', answer('odom'), self.control_qos)
        self.leader_takers.append(answer('leader'))
        self.leader_node = self.leader_node or node

    def _share_leader_pose(self) -> None:
        """One leader pose subscription for the followers of this process, on the first one's
        node, as the project's formation process has (one_process.shared_subscriptions)."""
        takers = list(self.leader_takers)

        def fan_out(data: bytes) -> None:
            for take in takers:
                take(data)
        self._sub(self.leader_node, 'pose', '/formation/leader_pose', fan_out, self.control_qos)

    def _make_recorder(self, _: str) -> None:
        """Every topic; beside the checker not the robots' odometry and commands: the project's
        recorder takes those from the checker's subscriptions (one_process.shared_subscriptions).
        """
        beside = 'checker' in self.roles
        self._listener('floor_recorder', lambda topic: not (
            beside and topic.endswith(('/odom', '/cmd_vel'))))

    def _make_checker(self, _: str) -> None:
        """What the checker subscribes to: the leader's odometry and command, every robot's
        odometry and command."""
        self._listener('floor_checker', lambda topic: topic.endswith(('/odom', '/cmd_vel')))

    def _listener(self, name: str, wanted: Callable[[str], bool] = lambda _: True) -> None:
        node = self._node(name)
        for topic, kind in self.topics().items():
            if wanted(topic):
                checked = name == 'floor_checker'
                self._sub(node, kind, topic, self._count, self.monitored if checked else None)

    # --- the clock -------------------------------------------------------------------------
    def _count(self, _: bytes) -> None:
        self.counted += 1

    def _answer_of(self, topic: str) -> Callable[[bytes], None]:
        def callback(data: bytes) -> None:
            k = step_of(data)
            if k < self.step:
                return
            self.answered.setdefault(k, set()).add(topic)
            while len(self.answered.get(self.step, ())) == len(self.followers) + 1:
                del self.answered[self.step]
                self.step += 1
                if self.step <= self.steps:
                    self.tick()
                else:
                    self.finished = time.monotonic()
                    break
        return callback

    def tick(self) -> None:
        self.clock_pub.publish(stamped(self.templates['clock'], self.step))

    @property
    def done(self) -> bool:
        return self.step > self.steps

    def graph_ready(self, node: Any) -> bool:
        """Every subscription of the pattern matched (seen from the clock's node)."""
        want = {'/clock': 2 + len(self.followers),
                '/formation/leader_pose': self.leader_subscribers}
        # the controller's, the checker's, and the recorder's unless it is beside the checker
        # (the clock runs beside both, or apart from both, in every layout)
        beside = 'recorder' in self.roles and 'checker' in self.roles
        for n in self.followers:
            want[f'/{n}/odom'] = 2 if beside else 3
        return all(node.count_subscribers(t) >= c for t, c in want.items()) and all(
            node.count_publishers(f'/{n}/cmd_vel') >= 1 for n in self.followers)


def _init(domain: int) -> Any:
    import rclpy
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain)
    return context


def _executor(context: Any, nodes: List[Any]) -> Any:
    from rclpy.experimental import EventsExecutor
    executor = EventsExecutor(context=context)
    for node in nodes:
        executor.add_node(node)
    return executor


def _close(context: Any, executor: Any, nodes: List[Any]) -> None:
    import rclpy
    executor.shutdown()
    for node in nodes:
        node.destroy_node()
    rclpy.shutdown(context=context)


def floor_factor(seconds: float, followers: int, listeners: bool = True,
                 pipelined: bool = False) -> float:
    """The one-process floor's real-time factor (``listeners`` False: without the recorder-
    and checker-like subscribers)."""
    roles = roles_of('one process', followers)[0]
    if not listeners:
        roles = [r for r in roles if r not in ('recorder', 'checker')]
    context = _init(next_domain())
    pattern = Pattern(context, roles, followers, int(round(seconds / (TAU_NS * 1e-9))),
                      pipelined=pipelined)
    executor = _executor(context, pattern.nodes)
    time.sleep(1.0)                                      # discovery, in one process: matched
    for _ in range(20):
        executor.spin_once(timeout_sec=0.05)
    start = time.monotonic()
    pattern.tick()
    while not pattern.done and time.monotonic() - start < 600:
        executor.spin_once(timeout_sec=0.5)
    wall = pattern.finished - start
    _close(context, executor, pattern.nodes)
    return pattern.steps * TAU_NS * 1e-9 / wall


def _child(roles: List[str], followers: int, steps: int, domain: int, realtime: float,
           pipelined: bool, tf_every: int, monitoring: bool = False,
           leader_subscribers: int = 0) -> None:
    """One process of a multi-process floor: spin ``roles`` until SIGTERM; the clock's process
    waits for the whole graph, runs every step and prints its real-time factor; in realtime
    every robot process prints its robots' rates over ``realtime`` seconds."""
    stop: List[int] = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    context = _init(domain)
    pattern = Pattern(context, roles, followers, steps, realtime > 0, pipelined, tf_every,
                      monitoring, leader_subscribers)
    executor = _executor(context, pattern.nodes)
    if 'clock' in roles:
        while not pattern.graph_ready(pattern.nodes[0]) and not stop:
            executor.spin_once(timeout_sec=0.1)
        settle = time.monotonic() + 2.0
        while time.monotonic() < settle:
            executor.spin_once(timeout_sec=0.05)
        start = last = time.monotonic()
        pattern.tick()
        moved = pattern.step
        while not pattern.done and not stop and time.monotonic() - start < 600:
            executor.spin_once(timeout_sec=0.1)
            if pattern.step != moved:
                moved, last = pattern.step, time.monotonic()
            elif time.monotonic() - last > 0.5:          # a message lost at start: tick again
                pattern.tick()
                last = time.monotonic()
        print(f'factor {pattern.steps * TAU_NS * 1e-9 / (pattern.finished - start):.4f}',
              flush=True)
    elif realtime > 0:
        begin = time.monotonic() + 3.0                   # the timers run from the start
        while time.monotonic() < begin and not stop:
            executor.spin_once(timeout_sec=0.1)
        first, cpu = dict(pattern.published), time.process_time()
        while time.monotonic() < begin + realtime and not stop:
            executor.spin_once(timeout_sec=0.1)
        cpu = 100.0 * (time.process_time() - cpu) / realtime
        rates = [(pattern.published[n] - first[n]) / realtime for n in first]
        print(f'rates {" ".join(f"{r:.2f}" for r in rates)}\ncpu {cpu:.1f}', flush=True)
    while not stop:
        executor.spin_once(timeout_sec=0.1)
    _close(context, executor, pattern.nodes)


def _spawn(groups: List[List[str]], followers: int, steps: int, realtime: float,
           pipelined: bool = False, tf_every: int = 1, monitoring: bool = False
           ) -> List[subprocess.Popen]:  # type: ignore[type-arg]
    domain = next_domain()
    # the clock's, and one per process of followers
    leader_subscribers = 1 + sum(any(r.startswith('ctrl:') for r in g) for g in groups)
    return [subprocess.Popen(
        [sys.executable, __file__, '--child', ','.join(g), '--followers', str(followers),
         '--steps', str(steps), '--domain', str(domain), '--realtime', str(realtime),
         '--tf-every', str(tf_every), '--leader-subscribers', str(leader_subscribers)]
        + (['--pipelined'] if pipelined else [])
        + ['--monitoring', 'on' if monitoring else 'off'],
        stdout=subprocess.PIPE, text=True,
        env=dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')) for g in groups]


def _end(procs: List[subprocess.Popen]) -> None:  # type: ignore[type-arg]
    for proc in procs:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
    for proc in procs:
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()


def layout_floor(seconds: float, followers: int, layout: str, pipelined: bool = False
                 ) -> float:
    """The floor of a lockstep ``layout`` (one of LAYOUTS): its real-time factor."""
    if layout == 'one process':
        return floor_factor(seconds, followers, pipelined=pipelined)
    groups = roles_of(layout, followers)
    procs = _spawn(groups, followers, int(round(seconds / (TAU_NS * 1e-9))), 0.0, pipelined)
    clock = next(p for p, g in zip(procs, groups) if 'clock' in g)
    try:
        line = clock.stdout.readline() if clock.stdout else ''
    finally:
        _end(procs)
    found = re.match(r'factor ([0-9.]+)', line)
    return float(found.group(1)) if found else float('nan')


@dataclass
class RealtimeFloor:
    """The realtime floor of one layout."""

    rates: List[float]          #: each robot's odometry rate [Hz]
    cpu: List[float]            #: each process's CPU [% of one core]: the station's first

    @property
    def mean(self) -> float:
        return statistics.mean(self.rates) if self.rates else float('nan')

    @property
    def slowest(self) -> float:
        return min(self.rates, default=float('nan'))


def realtime_floor(seconds: float, followers: int, one_process: bool = False,
                   tf_every: int = 1, monitoring: bool = True) -> RealtimeFloor:
    """The realtime floor of a ground station (the leader and the two counting subscribers)
    and one robot process of ``followers`` robots, or of all of it in one process; every
    robot's TF every ``tf_every``-th step; ``monitoring``: with the project's realtime
    monitoring QoS (its default)."""
    robots = [r for i in range(followers) for r in (f'sim:robot{i + 1}', f'ctrl:robot{i + 1}')]
    station = ['leader', 'recorder', 'checker']
    groups = [station + robots] if one_process else [station, robots]
    procs = _spawn(groups, followers, 0, seconds, tf_every=max(1, tf_every),
                   monitoring=monitoring)
    rates: List[float] = []
    cpu: List[float] = []
    try:
        for proc in procs:
            for _ in range(2):
                words = (proc.stdout.readline() if proc.stdout else '').split()
                if words[:1] == ['rates']:
                    rates += [float(r) for r in words[1:]]
                elif words[:1] == ['cpu']:
                    cpu.append(float(words[1]))
    finally:
        _end(procs)
    return RealtimeFloor(rates, cpu)


def _run_env(root: Path) -> Dict[str, str]:
    """The environment of a project run by the checkout at ``root``: a domain of its own, and
    that checkout's own numba cache (env.sh's default), never this one's."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(next_domain(hold=False)))
    env.pop('NUMBA_CACHE_DIR', None)
    return env


def project_factor(seconds: float, layout: str, root: Path = ROOT) -> float:
    """The lockstep clock's own real-time factor of an Example 2 run of ``layout``,
    recording, by the checkout at ``root`` (this one by default). The CPU the whole run took
    (every process, start-up included) per simulated second goes to CPU."""
    extra = {'one process': ['--single-process'], 'process per node': [],
             'ground station + 2 robot processes': ['--processes', '2']}[layout]
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / 'run'
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        subprocess.run([str(root / 'scripts' / 'run_formation.sh'),
                        str(root / 'config' / 'example2_pentagon.yaml'), '--lockstep', *extra,
                        '--duration', f'{seconds:g}', '--no-analyze', '--out', str(out)],
                       capture_output=True, text=True, timeout=900,
                       env=_run_env(root))
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        CPU.setdefault((str(root), layout), []).append(
            (after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime) / seconds)
        log = out / 'logs' / ('lockstep_clock.log' if layout == 'process per node'
                              else 'formation.log')
        found = re.search(r'real-time factor ([0-9.]+)', log.read_text()) \
            if log.exists() else None
        return float(found.group(1)) if found else float('nan')


def _median(values: List[float]) -> float:
    return statistics.median(values) if values else float('nan')


def main(argv: Optional[List[str]] = None) -> int:
    # the project's runs measured with their compiled hot paths from the start: a process
    # otherwise loads them after 30 000 messages on the Python path (a first second or two)
    os.environ.setdefault('FORMATION_CONTROL_COMPILE_AFTER', '0')
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--seconds', type=float, default=20.0, help='simulated time [s]')
    parser.add_argument('--followers', type=int, default=5)
    parser.add_argument('--skip-project', action='store_true', help='the floors only')
    parser.add_argument('--repeat', type=int, default=1,
                        help='measure each figure R times, interleaved; print the median')
    parser.add_argument('--layouts', nargs='+', default=list(SHORT), choices=list(SHORT),
                        help='one (one process), per-node (one process per node), station '
                        '(ground station + 2 robot processes); default all')
    parser.add_argument('--realtime-followers', type=int, default=0,
                        help='also the realtime floor of M followers (0: none)')
    parser.add_argument('--pipelined', action='store_true',
                        help='the floors also with the pipelined step contract')
    parser.add_argument('--tf-every', type=int, default=1,
                        help='realtime: the robots\' TF every this many steps')
    parser.add_argument('--compare', type=Path, metavar='CHECKOUT',
                        help='also the project figures of another checkout (e.g. an earlier '
                        'commit, set up with its scripts/setup.sh), interleaved')
    parser.add_argument('--monitoring', choices=('on', 'off', 'both'), default='both',
                        help="realtime: the floor with the project's monitoring QoS (a 0.5 s "
                        'deadline and a 1 s liveliness lease on every odometry and command, '
                        'the realtime default), without it (qos_deadline:=0 '
                        'qos_liveliness_lease:=0), or both (default)')
    parser.add_argument('--child', help=argparse.SUPPRESS)
    parser.add_argument('--steps', type=int, default=0, help=argparse.SUPPRESS)
    parser.add_argument('--domain', type=int, default=0, help=argparse.SUPPRESS)
    parser.add_argument('--realtime', type=float, default=0.0, help=argparse.SUPPRESS)
    parser.add_argument('--leader-subscribers', type=int, default=0, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    args.layouts = [SHORT[name] for name in args.layouts]
    if args.child:
        _child(args.child.split(','), args.followers, args.steps, args.domain, args.realtime,
               args.pipelined, args.tf_every, args.monitoring == 'on', args.leader_subscribers)
        return 0
    floors: Dict[str, List[float]] = {layout: [] for layout in args.layouts}
    projects: Dict[str, List[float]] = {layout: [] for layout in args.layouts}
    others: Dict[str, List[float]] = {layout: [] for layout in args.layouts}
    if 'one process' not in floors:
        floors['one process'] = []
    for _ in range(args.repeat):
        for layout in floors:
            floors[layout].append(layout_floor(args.seconds, args.followers, layout))
            if not args.skip_project and layout in projects:
                projects[layout].append(project_factor(args.seconds, layout))
            if args.compare and layout in others:
                others[layout].append(project_factor(args.seconds, layout, args.compare))
    one = _median(floors['one process'])
    print(f'lockstep, Example 2 ({args.followers} followers), {args.seconds:g} s simulated, '
          f'median of {args.repeat}; real-time factors')
    for layout in args.layouts:
        floor = _median(floors[layout])
        line = f'  {layout:36s} floor {floor:6.2f} ({floor / one:4.2f} of the one-process floor)'
        if projects[layout]:
            project = _median(projects[layout])
            line += (f'; project {project:5.2f} = {project / floor:4.2f} of its floor, '
                     f'{project / one:4.2f} of the one-process floor; CPU '
                     f'{_median(CPU[(str(ROOT), layout)]):.3f} s a simulated s')
            if len(projects[layout]) > 1:     # each run against the floor measured just before
                line += (f'\n  {"":36s} run by run, project / floor: ' + ', '.join(
                    f'{p / f:.2f}' for p, f in zip(projects[layout], floors[layout])))
        if others[layout]:
            other = _median(others[layout])
            line += (f'\n  {"":36s} {args.compare}: {other:5.2f} = {other / floor:4.2f} of '
                     f'its floor, {other / one:4.2f} of the one-process floor; CPU '
                     f'{_median(CPU[(str(args.compare), layout)]):.3f} s a simulated s')
        print(line, flush=True)
    if args.realtime_followers:
        ways = {'on': [True], 'off': [False], 'both': [True, False]}[args.monitoring]
        for monitoring in ways:
            rt = realtime_floor(20.0, args.realtime_followers, tf_every=args.tf_every,
                                monitoring=monitoring)
            print(f'realtime floor, {args.realtime_followers} followers, ground station + 1 '
                  f'robot process, 20 s, {"with" if monitoring else "without"} the monitoring '
                  f'QoS: odometry {rt.mean:.1f} Hz mean, {rt.slowest:.1f} Hz slowest robot; '
                  'CPU (% of one core) station ' + ', robots '.join(f'{c:.0f}' for c in rt.cpu),
                  flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
