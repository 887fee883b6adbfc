"""Who on the graph listens to the formation's topics (their names: core.topics)."""
from __future__ import annotations

from typing import Any, Dict, List, Sequence, Set, Tuple

from rclpy.node import Node

from formation_control.core.topics import (DIAGNOSTICS_TOPIC, LEADER_CMD_TOPIC, LEADER_ODOM_TOPIC,
                                           LEADER_POSE_TOPIC, MARKERS_TOPIC, REFERENCE_PATH_TOPIC)


#: The name the graph gives an endpoint discovered before the name of its node.
UNKNOWN_NODE = '_NODE_NAME_UNKNOWN_'


def node_of(info: Any) -> str:
    """The full name of an endpoint's node (``/ns/name``, ``/name`` at the root) from its
    ``TopicEndpointInfo``."""
    return f'{info.node_namespace.rstrip("/")}/{info.node_name}'


def missing_subscriptions(node: Node, followers: Sequence[str],
                          listeners: Sequence[str]) -> List[str]:
    """What is not yet wired up in the formation graph, as seen from ``node``.

    Every follower's controller must subscribe to the leader pose and its own ``odom``, its
    robot_sim to its ``cmd_vel``; every node in ``listeners`` (e.g. ``checker``, ``recorder``)
    to the state topics (leader odom and command, every follower's odom and cmd_vel; a
    recorder also to the leader pose, the joint states and the reference path, and when a
    checker listens too, to what the checker publishes: markers, /diagnostics, every
    formation_error; a recorder that found those topics late lost their first seconds).
    Returns ``node <- topic`` items.
    """
    def subscribers(topic: str) -> Set[str]:
        names = set()
        for info in node.get_subscriptions_info_by_topic(topic):
            names.update({info.node_name, node_of(info)})
        return names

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
    cache: Dict[str, Set[str]] = {}
    missing = []
    for who, topic in need:
        if topic not in cache:
            cache[topic] = subscribers(topic)
        if who not in cache[topic]:
            missing.append(f'{who} <- {topic}')
    return missing
