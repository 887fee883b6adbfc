"""checker: flags every |omega_cmd| > w_max and every wheel saturation as it happens.

Subscribes to every follower's ``cmd_vel`` and ``odom`` and to the leader's command and
odometry. Each violation episode gives one log line when it starts (robot, time, position,
value) and one when it ends; /diagnostics carries one status per robot (``checker: <robot>``:
OK, WARN after wheel saturation, ERROR while or after w_max was exceeded or while a foreign
publisher is on its topics) every ``diagnostics_period``; at shutdown a JSON summary goes to
``summary_path``; ``fail_on_violation`` makes the exit code 1 if any. It also publishes what a
viewer shows: ``/formation/markers`` (slots, polygon, leader, bodies, violations) and per
follower ``/<robot>/formation_error`` (geometry_msgs/Vector3Stamped: e_x, e_y [m] in the world
frame and D [m] in ``vector.z``).

A command counts as the robot's own when it answers one of the robot's states (its stamp is an
odometry stamp, as follower_controller sends them); anything else on the topic is another
publisher's, counted apart (``foreign_commands``) with the publisher named in
``foreign_publishers``.

In realtime the checker requests a DDS deadline (``qos_deadline``, 0.5 s) and an automatic
liveliness lease (``qos_liveliness_lease``, 1 s) on every robot's command and state, as the
formation's nodes offer them: a robot silent for longer than the deadline while its publisher is
still there (a stalled node, a broken link) and a publisher that lost its liveliness (a hung or
killed process) are logged and turn that robot's diagnostics WARN; both are counted in the
summary. A publisher offering less (best effort, no deadline) is still heard through a second,
permissive subscription (one warning per topic), without deadline or liveliness checks.
"""
from __future__ import annotations

import json
import math
import time
from pathlib import Path as FilePath
from typing import Any, Dict, List, Optional, Set, Tuple

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist, TwistStamped, Vector3Stamped
from nav_msgs.msg import Odometry, Path
from visualization_msgs.msg import MarkerArray
from rclpy.clock import Clock as RclClock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from formation_control.core.formation import slot_goal
from formation_control.core.json_ready import json_ready
from formation_control.core.episodes import EpisodeTracker
from formation_control.core.inputs import pose_problem
from formation_control.core.kinematics import clamp_wheels
from formation_control.core.separation import ContactEpisode, SeparationMonitor
from formation_control.nodes.cdr import odometry_pose, twist_stamped
from formation_control.core.stamps import NS_PER_S, yaw_of
from formation_control.nodes.graph import (LEADER_CMD_TOPIC, LEADER_ODOM_TOPIC, LEADER_POSE_TOPIC,
                                           REFERENCE_PATH_TOPIC, UNKNOWN_NODE, WORLD_FRAME)
from formation_control.nodes.messages import finite, stamp_ns, time_msg
from formation_control.nodes.parameters import declare, declare_scenario, scenario_of, time_mode_of
from formation_control.nodes.qos import (declare_qos_monitoring, LATCHED_QOS, STATE_QOS,
                                         with_monitoring)
from formation_control.nodes.runtime import run
from formation_control.nodes.checker_watch import (DEADLINE_REPORT_PERIOD, EARLY_LIMIT, EARLY_WAIT,
                                                   MAX_VIOLATION_MARKERS,
                                                   REPLAY_NODE, WATCH_PER_TICK,
                                                   RobotWatch, robot_status, robot_summary,
                                                   separation_status, summary_line)
from formation_control.nodes.visuals import MARKERS_TOPIC, MarkerCache


#: The checker must see every command even when it falls behind (a burst, a fast replay): the
#: same reliable profile as the state topics, with a deep history.
MONITOR_QOS = QoSProfile(history=STATE_QOS.history, depth=1000,
                         reliability=STATE_QOS.reliability, durability=STATE_QOS.durability)


class Checker(Node):
    """Watches the formation's commands against w_max and the wheel limit."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('checker', **kwargs)
        declare_scenario(self)
        self.mode = time_mode_of(self)
        self.fail_on_violation = declare(self, 'fail_on_violation', False,
                                         'exit with status 1 when any w_max violation was seen')
        self.summary_path = declare(self, 'summary_path', '',
                                    'where to write the JSON summary at shutdown ("" = none)')
        period = declare(self, 'diagnostics_period', 1.0, 'period of /diagnostics [s]',
                         0.01, 3600.0)
        stamped = declare(self, 'cmd_vel_stamped', True, 'followers publish TwistStamped')
        self.scenario = scenario_of(self)
        self.tau = self.scenario.controller.sample_time
        omega_max = self.scenario.robot.omega_max
        self.robots: Dict[str, RobotWatch] = {
            name: RobotWatch(name, omega_max)
            for name in ('leader',) + self.scenario.follower_names}
        self.deadline, self.lease = declare_qos_monitoring(self, self.mode)
        self.monitor_qos = with_monitoring(MONITOR_QOS, self.deadline, self.lease)
        self.incompatible: Set[str] = set()
        self.watch_args: Dict[str, Tuple[Any, Any, bool]] = {}
        self.fallbacks: Dict[str, Any] = {}      # topic -> its permissive second subscription
        self.recent: Dict[str, Dict[bytes, int]] = {}    # topic -> bytes -> subscription
        self.foreign: Dict[Tuple[str, str], float] = {}  # (topic, node) -> first seen [s]
        self._watch(TwistStamped, LEADER_CMD_TOPIC, 'leader', self._on_cmd_stamped, raw=True)
        self._watch(Odometry, LEADER_ODOM_TOPIC, 'leader', self._on_odom, raw=True)
        for name in self.scenario.follower_names:
            if stamped:
                self._watch(TwistStamped, f'/{name}/cmd_vel', name, self._on_cmd_stamped,
                            raw=True)
            else:
                self._watch(Twist, f'/{name}/cmd_vel', name, self._on_cmd)
            self._watch(Odometry, f'/{name}/odom', name, self._on_odom, raw=True)
        self.t0 = 0.0
        self.create_subscription(Path, REFERENCE_PATH_TOPIC, self._on_reference_path,
                                 LATCHED_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.marker_cache = MarkerCache()
        self.markers_every = declare(self, 'markers_every', 10,
                                     'publish /formation/markers every this many leader states '
                                     '(0: never)', 0, 100000)
        self.markers_pub = self.create_publisher(MarkerArray, MARKERS_TOPIC, 10)
        self.errors_every = declare(self, 'errors_every', 10,
                                    'publish /<robot>/formation_error every this many states '
                                    'of the robot (0: never)', 0, 100000)
        self.leader_poses: Dict[int, Tuple[float, float, float]] = {}   # stamp -> pose
        formation = self.scenario.formation
        self.slots = {} if formation is None else dict(zip(formation.followers, formation.slots))
        self.error_pubs = {name: self.create_publisher(Vector3Stamped,
                                                       f'/{name}/formation_error', 10)
                           for name in self.slots}
        self.leader_states = 0
        # separation of the followers: per stamp once all reported (lockstep), else each
        # robot's newest position against the others' (realtime)
        self.separation = SeparationMonitor(self.scenario.barrier.separation,
                                            self.scenario.follower_names)
        self.positions_at: Dict[int, Dict[str, Tuple[float, float]]] = {}
        self.newest_positions: Dict[str, Tuple[float, float]] = {}
        self.create_timer(period, self._publish_diagnostics)
        # who publishes each robot's command and state: a publisher replaced by another is a
        # restarted node (checked on the steady clock, also while simulated time stands still)
        followers = self.scenario.follower_names
        sources = ([('leader', LEADER_ODOM_TOPIC, 'virtual_leader'),
                    ('leader', LEADER_POSE_TOPIC, 'virtual_leader'),
                    ('leader', LEADER_CMD_TOPIC, 'virtual_leader')]
                   + [(n, f'/{n}/cmd_vel', 'follower_controller') for n in followers]
                   + [(n, f'/{n}/odom', 'robot_sim') for n in followers])
        self.watched: Dict[Tuple[str, str, str], Set[bytes]] = {key: set() for key in sources}
        self.watch_cursor = 0
        self.create_timer(0.2, self._watch_publishers,
                          clock=RclClock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f'checking {len(self.robots)} robots against w_max = '
                               f'{omega_max:g} rad/s and wheel limit '
                               f'{self.scenario.robot.max_wheel_speed:g} rad/s')

    def _watch(self, msg_type: Any, topic: str, name: str, handler: Any,
               raw: bool = False) -> None:
        """Subscribe to a robot's topic with the monitoring QoS and its event callbacks
        (``raw``: the handler gets the serialized bytes). A publisher that offers a QoS this
        subscription cannot match (best effort, no deadline) is still heard: see
        :meth:`_on_incompatible`."""
        watch = self.robots[name]

        def on_message(msg: Any) -> None:
            if topic in watch.silent:
                watch.silent.discard(topic)
                self.get_logger().debug(f'{name}: {topic} back')
            watch.heard.add(topic)
            handler(name, msg)
        events = SubscriptionEventCallbacks(
            deadline=lambda info: self._on_deadline(watch, topic, info),
            liveliness=lambda info: self._on_liveliness(watch, topic, info),
            incompatible_qos=lambda info: self._on_incompatible(topic, info))
        self.create_subscription(msg_type, topic, self._once(topic, 0, on_message, raw),
                                 self.monitor_qos, event_callbacks=events, raw=raw)
        self.watch_args[topic] = (msg_type, on_message, raw)

    def _once(self, topic: str, source: int, callback: Any, raw: bool) -> Any:
        """``callback`` for subscription ``source`` (0: monitoring, 1: permissive) of
        ``topic``, each message once although both subscriptions may deliver it."""
        def deliver(msg: Any) -> None:
            if topic in self.fallbacks:
                key = msg if raw else bytes(str(msg), 'utf-8')
                recent = self.recent.setdefault(topic, {})
                other = recent.pop(key, None)
                if other is not None and other != source:
                    return                       # the other subscription had it first
                recent[key] = source
                while len(recent) > 4096:
                    del recent[next(iter(recent))]
            callback(msg)
        return deliver

    def _on_incompatible(self, topic: str, info: Any) -> None:
        """A publisher offers less than the monitoring QoS asks (best effort, no deadline or
        lease): a second, permissive subscription hears it, so the checker still sees every
        command; deadline and liveliness cannot be checked for that publisher."""
        if topic in self.incompatible:
            return
        self.incompatible.add(topic)
        msg_type, on_message, raw = self.watch_args[topic]
        permissive = QoSProfile(history=MONITOR_QOS.history, depth=MONITOR_QOS.depth,
                                reliability=ReliabilityPolicy.BEST_EFFORT,
                                durability=DurabilityPolicy.VOLATILE)
        self.fallbacks[topic] = self.create_subscription(
            msg_type, topic, self._once(topic, 1, on_message, raw), permissive, raw=raw)
        self.get_logger().warning(
            f'{topic}: a publisher offers a QoS the monitoring subscription cannot match (policy '
            f'{info.last_policy_kind}); it is heard through a best-effort subscription, without '
            'deadline or liveliness checks')

    def _on_deadline(self, watch: RobotWatch, topic: str, info: Any) -> None:
        """Requested deadline missed: silent while its publisher is there (stalled or cut)."""
        if topic not in watch.heard or topic in watch.silent:
            return
        if self.count_publishers(topic) == 0:
            return                        # the node stopped: not a fault of the link
        watch.silent.add(topic)
        watch.deadline_misses += 1
        # one line per topic every DEADLINE_REPORT_PERIOD at most (a lossy link misses often)
        now = time.monotonic()
        last, misses = watch.reported.get(topic, (-math.inf, 0))
        if now - last < DEADLINE_REPORT_PERIOD:
            watch.reported[topic] = (last, misses + 1)
            return
        watch.reported[topic] = (now, 0)
        more = f'; {misses} more since the last report' if misses else ''
        self.get_logger().warning(f'{watch.name}: no message on {topic} for more than '
                                  f'{self.deadline:g} s (deadline missed{more}; its publisher '
                                  'is still there: a stalled node or a broken link)')

    def _on_liveliness(self, watch: RobotWatch, topic: str, info: Any) -> None:
        """A publisher lost (hung or killed: no sign of life for the lease) or regained it."""
        watch.not_alive[topic] = int(info.not_alive_count)
        if info.not_alive_count_change > 0:
            watch.liveliness_lost += int(info.not_alive_count_change)
            self.get_logger().warning(
                f'{watch.name}: the publisher of {topic} lost its liveliness (no sign of life '
                f'for {self.lease:g} s: its node hung or was killed)')
        elif info.not_alive_count_change < 0 and info.alive_count_change > 0:
            self.get_logger().info(f'{watch.name}: the publisher of {topic} is alive again')

    def _on_odom(self, name: str, data: bytes) -> None:
        """Odometry as CDR bytes: the stamp (which commands answer it) and the position (see
        nodes.cdr). A state with a bad field is counted and not used."""
        watch = self.robots[name]
        stamp, x, y, qx, qy, qz, qw = odometry_pose(data)
        if stamp < 0 or pose_problem(x, y, qx, qy, qz, qw) is not None:
            watch.refused_states += 1
            return
        watch.position = (float(x), float(y))
        watch.yaw = yaw_of(qx, qy, qz, qw)
        watch.echo.published(stamp)
        self._settle_early(watch, stamp)
        if name == 'leader':
            self.leader_poses[stamp] = (float(x), float(y), watch.yaw)
            while len(self.leader_poses) > 256:
                del self.leader_poses[next(iter(self.leader_poses))]
            self._leader_state(stamp)
        else:
            self._formation_error(watch, stamp)
            self._separation(name, stamp, watch.position)

    def _separation(self, name: str, stamp: int, position: Tuple[float, float]) -> None:
        """Closest approach of the followers; one log line when a pair comes closer than 2 r
        (``safety.robot_radius``, centre to centre) and one when it is apart again."""
        if len(self.slots) < 2:
            return
        if self.mode == 'lockstep':
            at = self.positions_at.setdefault(stamp, {})
            at.setdefault(name, position)
            if len(at) < len(self.slots):
                while len(self.positions_at) > 256:
                    del self.positions_at[next(iter(self.positions_at))]
                return
            del self.positions_at[stamp]
            t = stamp / NS_PER_S - self.t0          # since the leader's t = 0
            started, ended = self.separation.sample(t, at)
        else:
            self.newest_positions[name] = position
            t = stamp / NS_PER_S - self.t0
            started, ended = self.separation.update(t, name, self.newest_positions)
        contact = self.separation.contact
        for a, b, d in started:
            self.get_logger().warning(
                f'{a} and {b} closer than 2 r = {contact:g} m at t = {t:.2f} s: '
                f'{d:.3f} m centre to centre')
        for a, b, episode in ended:
            self.get_logger().info(self._apart_line(a, b, episode))

    def _apart_line(self, a: str, b: str, episode: ContactEpisode) -> str:
        return (f'{a} and {b} apart again after t = {episode.end:.2f} s (closest '
                f'{episode.minimum:.3f} m at t = {episode.time:.2f} s)')

    def _formation_error(self, watch: RobotWatch, stamp: int) -> None:
        """/<robot>/formation_error: e_x, e_y [m] (world frame) and D [m] of (36) at the
        robot's state ``stamp``, against the leader pose of the same stamp (the newest one when
        that one is not here: realtime)."""
        pub = self.error_pubs.get(watch.name)
        if pub is None or not self.leader_poses:
            return
        watch.states += 1
        if not self.errors_every or (watch.states - 1) % self.errors_every:
            return
        lx, ly, lyaw = self.leader_poses.get(stamp) or next(reversed(self.leader_poses.values()))
        slot = self.slots[watch.name]
        gx, gy = slot_goal(lx, ly, lyaw, slot.radius, slot.angle)
        msg = Vector3Stamped()
        msg.header.stamp = time_msg(stamp)
        msg.header.frame_id = WORLD_FRAME
        msg.vector.x = gx - watch.position[0]
        msg.vector.y = gy - watch.position[1]
        msg.vector.z = math.hypot(msg.vector.x, msg.vector.y)
        pub.publish(msg)

    def _leader_state(self, stamp: int) -> None:
        """Every ``markers_every``-th leader state: the formation's markers at that instant
        (slots from the leader pose, every robot's body, every violation so far)."""
        self.leader_states += 1
        if not self.markers_every or (self.leader_states - 1) % self.markers_every:
            return
        leader = self.robots['leader']
        lx, ly = leader.position
        slots = [slot_goal(lx, ly, leader.yaw, slot.radius, slot.angle)
                 for slot in (self.scenario.formation.slots if self.scenario.formation else ())]
        robots = [(w.name, (w.position[0], w.position[1], w.yaw))
                  for w in self.robots.values() if w.name != 'leader']
        violations = [(w.name, e.x, e.y, e.peak)
                      for w in self.robots.values() for e in w.violations
                      if math.isfinite(e.x)][-MAX_VIOLATION_MARKERS:]
        barrier = self.scenario.barrier
        body = barrier.separation if barrier.enabled else self.scenario.robot.wheel_base
        self.markers_pub.publish(self.marker_cache.markers(
            time_msg(stamp), WORLD_FRAME, (lx, ly, leader.yaw), slots, robots, body,
            violations))

    def _settle_early(self, watch: RobotWatch, newest: Optional[int] = None) -> None:
        """Commands that came before the state they answer: decided once that state's time is
        here (``newest`` [ns]) or after EARLY_WAIT."""
        if not watch.early:
            return
        now = time.monotonic()
        waiting = []
        for v, omega, stamp, arrived in watch.early:
            if newest is not None and stamp <= newest:
                self._command_of(watch, v, omega, stamp, watch.echo.classify(stamp))
            elif now - arrived > EARLY_WAIT:
                self._command_of(watch, v, omega, stamp, 'own')
            else:
                waiting.append((v, omega, stamp, arrived))
        watch.early = waiting

    def _on_reference_path(self, msg: Path) -> None:
        self.t0 = stamp_ns(msg.header.stamp) / NS_PER_S     # the leader's t = 0

    def _on_cmd_stamped(self, name: str, data: bytes) -> None:
        """A TwistStamped as CDR bytes (see nodes.cdr)."""
        stamp, v, _, _, _, _, omega = twist_stamped(data)
        self._on_command(name, float(v), float(omega), stamp)

    def _on_cmd(self, name: str, msg: Twist) -> None:
        """An unstamped command (cmd_vel_stamped:=false): timed on arrival."""
        self._on_command(name, float(msg.linear.x), float(msg.angular.z), None)

    def _on_command(self, name: str, v: float, omega: float, stamp: Optional[int]) -> None:
        """A command on a robot's topic: the robot's own controller's when it answers one of
        the robot's states (see StateEcho), else another publisher's, counted apart. While no
        state of the robot was heard (a robot whose odometry is elsewhere) every command is
        taken as its own."""
        watch = self.robots[name]
        if stamp is None or watch.echo.newest < 0:
            self._command_of(watch, v, omega, stamp, 'own')
            return
        verdict = watch.echo.classify(stamp)
        if verdict == 'early':
            if len(watch.early) >= EARLY_LIMIT:
                self._settle_early(watch, watch.early[0][2])
            watch.early.append((v, omega, stamp, time.monotonic()))
            return
        self._command_of(watch, v, omega, stamp, verdict)

    def _command_of(self, watch: RobotWatch, v: float, omega: float, stamp: Optional[int],
                    verdict: str) -> None:
        """Count a command as the robot's own (``own``, ``repeat``) or a foreign one."""
        if verdict == 'foreign':
            watch.foreign_commands += 1
            if finite(v, omega):
                watch.foreign_max_abs_omega = max(watch.foreign_max_abs_omega, abs(omega))
            if not finite(v, omega) or abs(omega) > watch.omega_max:
                watch.foreign_over_omega_max += 1
            if watch.foreign_commands == 1:
                self.get_logger().error(
                    f'{watch.name}: a command that answers none of its states (another '
                    f'publisher; omega = {omega:.6g} rad/s): counted apart as foreign, the '
                    'robot does not follow it')
            return
        self._on_own_command(watch, v, omega, stamp)

    def _on_own_command(self, watch: RobotWatch, v: float, omega: float,
                        stamp: Optional[int]) -> None:
        if not finite(v, omega):
            # refused by the robot (it stops), but a controller that commanded it broke w_max
            watch.refused += 1
            watch.non_finite_commands += 1
        if stamp is not None:
            t = stamp / NS_PER_S - self.t0        # since the leader's t = 0 (reference path)
        else:
            t = self.get_clock().now().nanoseconds / NS_PER_S - self.t0
        step = int(round(t / self.tau))
        if stamp is not None:
            if stamp == watch.last_stamp:
                return   # the same command again (lockstep resends on a repeated tick)
            watch.last_stamp = stamp
        watch.commands += 1
        robot = self.scenario.robot
        if finite(v, omega):
            watch.max_abs_omega_cmd = max(watch.max_abs_omega_cmd, abs(omega))
            watch.max_abs_v_cmd = max(watch.max_abs_v_cmd, abs(v))
            saturated = clamp_wheels(v, omega, robot.wheel_radius, robot.wheel_base,
                                     robot.max_wheel_speed)[4]
            violation = abs(omega) > watch.omega_max
        else:
            saturated, violation = False, True
        if violation:
            watch.violation_steps.append(step)
        if saturated:
            watch.saturation_steps += 1
        self._episode(watch, watch.violation_track, True, violation, t, step, abs(omega),
                      f'|omega_cmd| = {abs(omega):.3f} rad/s > w_max = {watch.omega_max:g} rad/s')
        self._episode(watch, watch.saturation_track, False, saturated, t, step, abs(omega),
                      f'wheel saturation (v_cmd = {v:.3f} m/s, omega_cmd = {omega:.3f} rad/s)')

    def _episode(self, watch: RobotWatch, track: EpisodeTracker, violation: bool,
                 holds: bool, t: float, step: int, value: float, what: str) -> None:
        """One command's sample of a condition: a line when an episode starts and one when it
        ends."""
        x, y = watch.position
        change = track.sample(holds, t, step, value, x, y)
        if change == 'start':
            line = f'{watch.name}: {what} at t = {t:.2f} s, position ({x:.3f}, {y:.3f})'
            # one call site per severity: rclpy refuses a call site whose severity changes
            if violation:
                self.get_logger().error(line)
            else:
                self.get_logger().warning(line)
        elif change == 'end':
            episode = track.episodes[-1]
            label = 'w_max' if violation else 'the wheel limit'
            self.get_logger().info(f'{watch.name}: back within {label} at t = {t:.2f} s after '
                                   f'{episode.steps} steps (peak {episode.peak:.3f} rad/s)')

    def _watch_publishers(self) -> None:
        """Who publishes each robot's command and state: a node other than the formation's own
        (``/<robot>/follower_controller``, ``/<robot>/robot_sim``, ``/virtual_leader``, or
        ``/replay`` playing a run back) is a foreign publisher, logged once and counted; a new
        publisher of the formation's own after the first one is a restart."""
        keys = list(self.watched)
        if len(keys) > WATCH_PER_TICK:
            # a large formation: a slice per tick, each topic every few ticks (a graph query
            # costs ~0.1 ms with 50 robots; all 101 topics five times a second took 5 % of a
            # core)
            start = self.watch_cursor % len(keys)
            keys = (keys[start:] + keys[:start])[:WATCH_PER_TICK]
            self.watch_cursor = start + WATCH_PER_TICK
        for key in keys:
            known = self.watched[key]
            name, topic, kind = key
            infos = self.get_publishers_info_by_topic(topic)
            own = f'/{kind}' if name == 'leader' else f'/{name}/{kind}'
            for info in infos:
                node = f'{info.node_namespace.rstrip("/")}/{info.node_name}'
                if info.node_name == UNKNOWN_NODE:
                    continue          # discovered before its node's name: look again later
                if node not in (own, REPLAY_NODE) and (topic, node) not in self.foreign:
                    t = self.get_clock().now().nanoseconds / NS_PER_S - self.t0
                    self.foreign[(topic, node)] = t
                    when = (f'at t = {t:.2f} s' if self.t0 or self.mode == 'lockstep'
                            else "before the run's t = 0")
                    what = ('its commands are dropped by the robot and counted apart here'
                            if kind == 'follower_controller' else
                            'it is not used while it is out of reach of the real one')
                    self.get_logger().error(f'{name}: foreign publisher {node} on {topic} '
                                            f'(expected only {own}) {when}; {what}')
            now = {bytes(info.endpoint_gid) for info in infos
                   if f'{info.node_namespace.rstrip("/")}/{info.node_name}' == own}
            if not now:
                continue                  # gone for now: the next one to appear is a restart
            if known and now - known:
                t = self.get_clock().now().nanoseconds / NS_PER_S - self.t0
                self.robots[name].restarts.append({'node': kind, 'topic': topic, 'time': t})
                still = ', the old one is still there' if known & now else ''
                self.get_logger().warning(f'{name}: {kind} restarted (a new publisher on '
                                          f'{topic} at t = {t:.2f} s{still})')
            self.watched[key] = now

    def foreign_publishers(self) -> List[Dict[str, Any]]:
        """Every foreign publisher seen: topic, node, first seen [s since t = 0]."""
        return [{'topic': topic, 'node': node, 'first_seen': t}
                for (topic, node), t in sorted(self.foreign.items())]

    def _robot_of(self, topic: str) -> str:
        for name in self.robots:
            if name != 'leader' and topic.startswith(f'/{name}/'):
                return name
        return 'leader'

    def _publish_diagnostics(self) -> None:
        array = DiagnosticArray()
        array.header.stamp = self.get_clock().now().to_msg()
        foreign_by_robot: Dict[str, List[str]] = {}
        for (topic, node) in self.foreign:
            foreign_by_robot.setdefault(self._robot_of(topic), []).append(f'{node} on {topic}')
        for watch in self.robots.values():
            self._settle_early(watch)
            array.status.append(robot_status(watch, foreign_by_robot.get(watch.name, []),
                                             self.deadline))
        if len(self.slots) >= 2:
            array.status.append(separation_status(self.separation.report()))
        self.diag_pub.publish(array)

    def summary(self) -> Dict[str, Any]:
        """Per-robot summary (what goes to ``summary_path``)."""
        robots = {watch.name: robot_summary(watch) for watch in self.robots.values()}
        violating = [n for n, r in robots.items() if r['omega_violation_steps']]
        return {'sample_time': self.tau, 'violating_robots': violating, 'robots': robots,
                'foreign_publishers': self.foreign_publishers(),
                'incompatible_qos_topics': sorted(self.incompatible),
                'safety_enabled': self.scenario.barrier.enabled,
                'separation': self.separation.report().to_dict()}

    def finish(self) -> int:
        """Log the summary, write it, and return the process exit status."""
        for watch in self.robots.values():      # commands still waiting for their state
            for v, omega, stamp, _ in watch.early:
                self._command_of(watch, v, omega, stamp, 'own')
            watch.early = []
        summary = self.summary()
        for name, r in summary['robots'].items():
            self.get_logger().info(summary_line(name, r))
        if len(self.slots) >= 2:
            self.get_logger().info('summary ' + self.separation.report().line())
        for item in summary['foreign_publishers']:
            self.get_logger().warning(f'summary: foreign publisher {item["node"]} on '
                                      f'{item["topic"]} (from t = {item["first_seen"]:.2f} s)')
        if self.summary_path:
            path = FilePath(self.summary_path)
            text = json.dumps(json_ready(summary), indent=2) + '\n'
            tmp = path.with_name(path.name + '.part')
            try:
                path.parent.mkdir(parents=True, exist_ok=True)
                tmp.write_text(text)
                tmp.replace(path)           # never a half-written summary
                self.get_logger().info(f'summary written to {path}')
            except OSError as exc:
                tmp.unlink(missing_ok=True)
                self.get_logger().error(f'cannot write the summary to {path}: '
                                        f'{exc.strerror or exc}')
                return 1
        violated = bool(summary['violating_robots'])
        return 1 if (violated and self.fail_on_violation) else 0


def main(args: Optional[List[str]] = None) -> None:
    run(Checker, args, exit_code=lambda node: node.finish())


if __name__ == '__main__':
    main()
