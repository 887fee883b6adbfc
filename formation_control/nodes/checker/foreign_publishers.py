"""Who publishes each robot's command and state, as the checker watches it: a node other than
the formation's own is a foreign publisher (logged once, counted, named in the summary); a new
publisher of the formation's own after the first one is a restart."""
from __future__ import annotations

import time
from typing import Any, Callable, Dict, List, Optional, Sequence, Set, Tuple

from rclpy.node import Node

from formation_control.core.inputs.stamps import NS_PER_S
from formation_control.nodes.checker.robot_watch import REPLAY_NODE, RobotWatch, WATCH_PER_TICK
from formation_control.nodes.plumbing.graph import node_of, UNKNOWN_NODE
from formation_control.core.topics import LEADER_CMD_TOPIC, LEADER_ODOM_TOPIC, LEADER_POSE_TOPIC


#: How long [s] an answer of "another node publishes this command" is kept.
FOREIGN_KEPT = 0.2


def watched_sources(followers: Sequence[str]) -> List[Tuple[str, str, str]]:
    """(robot, topic, the node kind that should publish it) for every watched topic."""
    return ([('leader', LEADER_ODOM_TOPIC, 'virtual_leader'),
             ('leader', LEADER_POSE_TOPIC, 'virtual_leader'),
             ('leader', LEADER_CMD_TOPIC, 'virtual_leader')]
            + [(n, f'/{n}/cmd_vel', 'follower_controller') for n in followers]
            + [(n, f'/{n}/odom', 'robot_sim') for n in followers])


def own_node(name: str, kind: str) -> str:
    """The formation's own node of ``kind`` for robot ``name`` (the leader's at the root)."""
    return f'/{kind}' if name == 'leader' else f'/{name}/{kind}'


class PublisherWatch:
    """The publishers of the watched topics of ``robots``, looked up by :meth:`look` (a slice
    per call in a large formation). ``t0()`` is the run's t = 0 [s] (0 before it is known),
    ``lockstep`` says whether the clock is simulated."""

    def __init__(self, node: Node, robots: Dict[str, RobotWatch], followers: Sequence[str],
                 t0: Callable[[], float], lockstep: bool) -> None:
        self.node = node
        self.robots = robots
        self.t0 = t0
        self.lockstep = lockstep
        self.watched: Dict[Tuple[str, str, str], Set[bytes]] = {
            key: set() for key in watched_sources(followers)}
        #: robot -> its command topic and the node that should publish it
        self.command_of: Dict[str, Tuple[str, str]] = {
            name: (topic, own_node(name, kind)) for name, topic, kind in self.watched
            if topic.endswith('/cmd_vel')}
        self.cursor = 0
        #: (topic, node) -> first seen [s since t = 0]
        self.foreign: Dict[Tuple[str, str], float] = {}
        #: robot -> until when [s, monotonic] another node was last seen on its command
        self.foreign_until: Dict[str, float] = {}

    def _now(self) -> float:
        return self.node.get_clock().now().nanoseconds / NS_PER_S - self.t0()

    def look(self) -> None:
        """One round of lookups: a foreign publisher is logged once and counted; a new own
        publisher after the first is a restart (``RobotWatch.restarts``)."""
        keys = list(self.watched)
        if len(keys) > WATCH_PER_TICK:
            # a large formation: a slice per tick, each topic every few ticks (a graph query
            # costs ~0.1 ms with 50 robots; all 101 topics five times a second took 5 % of a
            # core)
            start = self.cursor % len(keys)
            keys = (keys[start:] + keys[:start])[:WATCH_PER_TICK]
            self.cursor = start + WATCH_PER_TICK
        for key in keys:
            name, topic, kind = key
            infos = self.node.get_publishers_info_by_topic(topic)
            own = own_node(name, kind)
            for info in infos:
                self._foreign(info, name, topic, kind, own)
            now = {bytes(info.endpoint_gid) for info in infos
                   if node_of(info) == own}
            if not now:
                continue                  # gone for now: the next one to appear is a restart
            known = self.watched[key]
            if known and now - known:
                t = self._now()
                self.robots[name].restarts.append({'node': kind, 'topic': topic, 'time': t})
                still = ', the old one is still there' if known & now else ''
                self.node.get_logger().warning(f'{name}: {kind} restarted (a new publisher on '
                                               f'{topic} at t = {t:.2f} s{still})')
            self.watched[key] = now

    def _foreign(self, info: Any, name: str, topic: str, kind: str, own: str) -> None:
        node = node_of(info)
        if info.node_name == UNKNOWN_NODE:
            return                        # discovered before its node's name: look again later
        if node in (own, REPLAY_NODE) or (topic, node) in self.foreign:
            return
        t = self._now()
        self.foreign[(topic, node)] = t
        when = (f'at t = {t:.2f} s' if self.t0() or self.lockstep
                else "before the run's t = 0")
        what = ('its commands are dropped by the robot and counted apart here'
                if kind == 'follower_controller' else
                'it is not used while it is out of reach of the real one')
        self.node.get_logger().error(f'{name}: foreign publisher {node} on {topic} '
                                     f'(expected only {own}) {when}; {what}')

    def only_own_publishes(self, name: str) -> bool:
        """Whether robot ``name``'s own controller (or a replay of a bag) is, right now, the
        only node publishing its command."""
        return self._others_now(name) is False

    def foreign_on_command(self, name: str) -> bool:
        """Whether a node other than robot ``name``'s own controller publishes its command
        now, or did during the run (its commands may be any of those on the topic)."""
        topic = self.command_of[name][0]
        return any(t == topic for t, _ in self.foreign) or self._others_now(name) is True

    def _others_now(self, name: str) -> Optional[bool]:
        """Whether a node other than the robot's own and a replay publishes its command now
        (None: nobody does). A graph query; an answer of yes is kept FOREIGN_KEPT s, so that a
        foreign flood costs a few queries a second."""
        if time.monotonic() < self.foreign_until.get(name, 0.0):
            return True
        topic, own = self.command_of[name]
        nodes = {node_of(info)
                 for info in self.node.get_publishers_info_by_topic(topic)}
        if not nodes:
            return None
        if nodes <= {own, REPLAY_NODE}:
            return False
        self.foreign_until[name] = time.monotonic() + FOREIGN_KEPT
        return True

    def summary(self) -> List[Dict[str, Any]]:
        """Every foreign publisher seen: topic, node, first seen [s since t = 0]."""
        return [{'topic': topic, 'node': node, 'first_seen': t}
                for (topic, node), t in sorted(self.foreign.items())]

    def by_robot(self) -> Dict[str, List[str]]:
        """The foreign publishers per robot ('<node> on <topic>')."""
        out: Dict[str, List[str]] = {}
        for (topic, node) in self.foreign:
            out.setdefault(self._robot_of(topic), []).append(f'{node} on {topic}')
        return out

    def _robot_of(self, topic: str) -> str:
        for name in self.robots:
            if name != 'leader' and topic.startswith(f'/{name}/'):
                return name
        return 'leader'
