"""The checker's subscriptions to a robot's topics, with QoS monitoring: a DDS deadline and an
automatic liveliness lease requested (as the formation's nodes offer them), and a second,
permissive subscription for a publisher that offers less, so that every message is still heard
(once)."""
from __future__ import annotations

import math
import time
from typing import Any, Callable, Dict, Optional, Set, Tuple

from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from formation_control.nodes.checker.robot_watch import DEADLINE_REPORT_PERIOD, RobotWatch
from formation_control.nodes.plumbing.qos import STATE_QOS, with_monitoring


#: The checker must see every command even when it falls behind (a burst, a fast replay): the
#: same reliable profile as the state topics, with a deep history.
MONITOR_QOS = QoSProfile(history=STATE_QOS.history, depth=1000,
                         reliability=STATE_QOS.reliability, durability=STATE_QOS.durability)

#: Messages remembered per topic heard twice, to deliver each once.
RECENT_PER_TOPIC = 4096


class MonitoredSubscriptions:
    """Subscriptions of ``node`` to its robots' topics with the monitoring QoS (deadline
    ``deadline`` [s], liveliness lease ``lease`` [s]; 0: none) and their QoS events."""

    def __init__(self, node: Node, deadline: float, lease: float) -> None:
        self.node = node
        self.deadline, self.lease = deadline, lease
        self.qos = with_monitoring(MONITOR_QOS, deadline, lease)
        #: topics where a publisher offered less than the monitoring QoS
        self.incompatible: Set[str] = set()
        self.args: Dict[str, Tuple[Any, Any, bool]] = {}
        self.fallbacks: Dict[str, Any] = {}      # topic -> its permissive second subscription
        self.recent: Dict[str, Dict[bytes, int]] = {}    # topic -> message -> subscription
        #: topic -> who else in the process takes each of its messages, before the checker (the
        #: recorder: formation_control.nodes.one_process.shared_subscriptions)
        self.taps: Dict[str, Callable[[bytes], None]] = {}

    def tap(self, topic: str, take: Callable[[bytes], None]) -> Optional[str]:
        """Hand every message of ``topic`` this checker hears (once, as CDR bytes) to ``take``
        first; returns the topic's type (``pkg/msg/Name``), or None, and nothing changes, when
        the checker does not take ``topic`` raw or someone already taps it."""
        args = self.args.get(topic)
        if args is None or not args[2] or topic in self.taps:
            return None
        self.taps[topic] = take
        msg_type = args[0]
        return f'{msg_type.__module__.split(".")[0]}/msg/{msg_type.__name__}'

    def watch(self, watch: RobotWatch, msg_type: Any, topic: str,
              handler: Callable[[str, Any], None], raw: bool = False) -> None:
        """Subscribe to ``topic`` of robot ``watch``: ``handler(name, message)`` per message
        (``raw``: the serialized bytes). A publisher that offers a QoS this subscription cannot
        match (best effort, no deadline) is still heard: see :meth:`_on_incompatible`."""
        name = watch.name

        def on_message(msg: Any) -> None:
            if topic in watch.silent:
                watch.silent.discard(topic)
                self.node.get_logger().debug(f'{name}: {topic} back')
            watch.heard.add(topic)
            handler(name, msg)
        events = SubscriptionEventCallbacks(
            deadline=lambda info: self._on_deadline(watch, topic, info),
            liveliness=lambda info: self._on_liveliness(watch, topic, info),
            incompatible_qos=lambda info: self._on_incompatible(topic, info))
        self.node.create_subscription(msg_type, topic, self._once(topic, 0, on_message, raw),
                                      self.qos, event_callbacks=events, raw=raw)
        self.args[topic] = (msg_type, on_message, raw)

    def _once(self, topic: str, source: int, callback: Callable[[Any], None],
              raw: bool) -> Callable[[Any], None]:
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
                while len(recent) > RECENT_PER_TOPIC:
                    del recent[next(iter(recent))]
            tap = self.taps.get(topic)
            if tap is not None:
                tap(msg)
            callback(msg)
        return deliver

    def _on_incompatible(self, topic: str, info: Any) -> None:
        """A publisher offers less than the monitoring QoS asks (best effort, no deadline or
        lease): a second, permissive subscription hears it, so the checker still sees every
        command; deadline and liveliness cannot be checked for that publisher."""
        if topic in self.incompatible:
            return
        self.incompatible.add(topic)
        msg_type, on_message, raw = self.args[topic]
        permissive = QoSProfile(history=MONITOR_QOS.history, depth=MONITOR_QOS.depth,
                                reliability=ReliabilityPolicy.BEST_EFFORT,
                                durability=DurabilityPolicy.VOLATILE)
        self.fallbacks[topic] = self.node.create_subscription(
            msg_type, topic, self._once(topic, 1, on_message, raw), permissive, raw=raw)
        self.node.get_logger().warning(
            f'{topic}: a publisher offers a QoS the monitoring subscription cannot match (policy '
            f'{info.last_policy_kind}); it is heard through a best-effort subscription, without '
            'deadline or liveliness checks')

    def _on_deadline(self, watch: RobotWatch, topic: str, info: Any) -> None:
        """Requested deadline missed: silent while its publisher is there (stalled or cut)."""
        if topic not in watch.heard or topic in watch.silent:
            return
        if self.node.count_publishers(topic) == 0:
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
        self.node.get_logger().warning(
            f'{watch.name}: no message on {topic} for more than {self.deadline:g} s (deadline '
            f'missed{more}; its publisher is still there: a stalled node or a broken link)')

    def _on_liveliness(self, watch: RobotWatch, topic: str, info: Any) -> None:
        """A publisher lost (hung or killed: no sign of life for the lease) or regained it."""
        watch.not_alive[topic] = int(info.not_alive_count)
        if info.not_alive_count_change > 0:
            watch.liveliness_lost += int(info.not_alive_count_change)
            self.node.get_logger().warning(
                f'{watch.name}: the publisher of {topic} lost its liveliness (no sign of life '
                f'for {self.lease:g} s: its node hung or was killed)')
        elif info.not_alive_count_change < 0 and info.alive_count_change > 0:
            self.node.get_logger().info(f'{watch.name}: the publisher of {topic} is alive again')
