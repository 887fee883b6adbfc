"""What the nodes of one process take through one subscription instead of one each.

rclpy gives every node its own subscriptions, and every message then reaches every one of
them: DDS keeps a copy per reader, and the executor takes and dispatches each copy on its one
thread. With 50 followers in a process that is 50 deliveries of each leader pose. These are
taken once per process here, before the executor spins:

- /clock under sim time: every node's clock is driven by the first node's time source;
- the leader pose: the first follower's subscription hands each message to every follower of
  the process, in the formation's order, and the others' subscriptions go. The graph then
  lists one follower controller on the leader pose; ``graph.missing_subscriptions`` counts a
  follower whose controller is on its own odometry as served (see there).
"""
from __future__ import annotations

from typing import Callable, List, Optional, Sequence

from rclpy.node import Node

from formation_control.nodes.checker.checker import Checker
from formation_control.nodes.follower.follower_controller import FollowerController
from formation_control.nodes.recording.recorder import Tap


def share_time_source(nodes: Sequence[Node]) -> int:
    """Under sim time, one /clock subscription for the whole process: every node's clock is
    driven by the first node's time source (rclpy gives each node its own, and each one
    deserialised every /clock tick: 14 a step in a one-process lockstep run). Returns how many
    subscriptions were saved."""
    hub = getattr(nodes[0], '_time_source', None) if nodes else None
    if hub is None or not hub.ros_time_is_active:
        return 0
    saved = 0
    for node in nodes[1:]:
        source = getattr(node, '_time_source', None)
        if source is None or source is hub or not source.ros_time_is_active:
            continue
        source.detach_node()               # its /clock subscription goes
        hub.attach_clock(node.get_clock())
        saved += 1
    return saved


class LeaderPoseFanOut:
    """The callback of the one leader pose subscription of a process: each message to every
    follower's ``on_leader_pose``, in order (what the followers publish in answer goes out in
    that order too)."""

    def __init__(self, takers: List[Callable[[bytes], None]]) -> None:
        self.takers = takers

    def __call__(self, data: bytes) -> None:
        for take in self.takers:
            take(data)


def share_leader_pose(nodes: Sequence[Node]) -> int:
    """One leader pose subscription for the followers of the process (the first follower's);
    returns how many subscriptions were saved. Call it before the executor spins: a message is
    then never taken by a subscription that is going."""
    followers = [n for n in nodes if isinstance(n, FollowerController)]
    if len(followers) < 2:
        return 0
    for follower in followers[1:]:
        follower.destroy_subscription(follower.leader_subscription)
        follower.leader_subscription = followers[0].leader_subscription
    hub = followers[0].leader_subscription
    hub.callback = LeaderPoseFanOut([f.on_leader_pose for f in followers])
    return len(followers) - 1


def recorder_tap(checker: Optional[Checker]) -> Optional[Tap]:
    """What a recorder beside ``checker`` takes the robots' state topics from: the checker's
    monitored subscriptions (None without a checker in the process)."""
    return None if checker is None else checker.subscriptions_.tap
