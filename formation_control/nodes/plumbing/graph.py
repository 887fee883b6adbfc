"""Who on the graph listens to the formation's topics (their names: core.topics)."""
from __future__ import annotations

from typing import Any, Dict, List, Optional, Sequence, Set, Tuple

from rclpy.node import Node

from formation_control.core.topics import (DIAGNOSTICS_TOPIC, LEADER_CMD_TOPIC, LEADER_ODOM_TOPIC,
                                           LEADER_POSE_TOPIC, MARKERS_TOPIC, REFERENCE_PATH_TOPIC)


#: The last part of a follower controller's full name (``/<follower>/follower_controller``).
CONTROLLER = '/follower_controller'
#: The name the graph gives an endpoint discovered before the name of its node.
UNKNOWN_NODE = '_NODE_NAME_UNKNOWN_'


def node_of(info: Any) -> str:
    """The full name of an endpoint's node (``/ns/name``, ``/name`` at the root) from its
    ``TopicEndpointInfo``."""
    return f'{info.node_namespace.rstrip("/")}/{info.node_name}'


def participant_of(info: Any) -> bytes:
    """The DDS participant (the process, for rclpy) of an endpoint: the GUID prefix, the first
    12 bytes of its ``endpoint_gid``."""
    return bytes(info.endpoint_gid)[:12]


def _by_node(infos: Any) -> Dict[str, Set[bytes]]:
    """node name (bare and full) -> the participants of its endpoints among ``infos``."""
    names: Dict[str, Set[bytes]] = {}
    for info in infos:
        for name in (info.node_name, node_of(info)):
            names.setdefault(name, set()).add(participant_of(info))
    return names


class _Listeners:
    """Who subscribes to each topic, as seen from one node: full node names (and the graph's
    bare names), and the DDS participants of each (one graph query per topic)."""

    def __init__(self, node: Node) -> None:
        self.node = node
        self.cache: Dict[str, Dict[str, Set[bytes]]] = {}
        #: node name -> its participants (one query of each topic below, when first asked)
        self.nodes: Optional[Dict[str, Set[bytes]]] = None

    def of(self, topic: str) -> Dict[str, Set[bytes]]:
        """node name -> the participants it subscribes to ``topic`` from."""
        if topic not in self.cache:
            self.cache[topic] = _by_node(self.node.get_subscriptions_info_by_topic(topic))
        return self.cache[topic]

    def participants(self, who: str) -> Set[bytes]:
        """The participants of the nodes named ``who`` (from the publishers every rclpy node
        has: /rosout, /parameter_events)."""
        if self.nodes is None:
            self.nodes = _by_node([i for topic in ('/rosout', '/parameter_events')
                                   for i in self.node.get_publishers_info_by_topic(topic)])
        return self.nodes.get(who, set())

    def takes(self, who: str, topic: str) -> bool:
        """``who`` (a node name) takes ``topic``: through a subscription of its own, or one
        its process shares (formation_control.nodes.one_process.shared_subscriptions). A
        follower controller takes the leader pose through a follower controller of the same
        participant; a recorder takes what a checker of its participant takes (one built
        beside a checker takes those topics through it from its start; one composed without
        that subscribes itself within 0.5 s of the topic's first publisher)."""
        listeners = self.of(topic)
        if who in listeners:
            return True
        if 'recorder' in who.rsplit('/', 1)[-1]:
            # the recorder beside the checker writes what the checker's subscriptions hear
            mine = self.participants(who)
            return any('checker' in name.rsplit('/', 1)[-1] and bool(mine & participants)
                       for name, participants in listeners.items())
        if topic != LEADER_POSE_TOPIC or not who.endswith(CONTROLLER):
            return False
        own = self.of(f'{who[:-len(CONTROLLER)]}/odom').get(who, set())
        return any(name.endswith(CONTROLLER) and bool(own & participants)
                   for name, participants in listeners.items())


def missing_subscriptions(node: Node, followers: Sequence[str],
                          listeners: Sequence[str]) -> List[str]:
    """What is not yet wired up in the formation graph, as seen from ``node``.

    Every follower's controller must subscribe to the leader pose (or share its process's
    subscription of it, see ``_Listeners.takes``) and its own ``odom``, its robot_sim
    to its ``cmd_vel``; every node in ``listeners`` (e.g. ``checker``, ``recorder``) to the
    state topics (leader odom and command, every follower's odom and cmd_vel; a recorder also
    to the leader pose, the joint states and the reference path, and when a checker listens
    too, to what the checker publishes: markers, /diagnostics, every formation_error; a
    recorder that found those topics late lost their first seconds). Returns ``node <- topic``
    items.
    """
    graph = _Listeners(node)
    need: List[Tuple[str, str]] = []
    for f in followers:
        need += [(f'/{f}/follower_controller', LEADER_POSE_TOPIC),
                 (f'/{f}/follower_controller', f'/{f}/odom'),
                 (f'/{f}/robot_sim', f'/{f}/cmd_vel')]
    state = [LEADER_ODOM_TOPIC, LEADER_CMD_TOPIC] + [
        f'/{f}/{t}' for f in followers for t in ('odom', 'cmd_vel')]
    recorded = (state + [LEADER_POSE_TOPIC, REFERENCE_PATH_TOPIC]
                + [f'/{f}/joint_states' for f in followers])
    if any('checker' in listener for listener in listeners):
        recorded += [MARKERS_TOPIC, DIAGNOSTICS_TOPIC] + [f'/{f}/formation_error'
                                                          for f in followers]
    for listener in listeners:
        need += [(listener, t) for t in (recorded if 'recorder' in listener else state)]
    return [f'{who} <- {topic}' for who, topic in need if not graph.takes(who, topic)]
