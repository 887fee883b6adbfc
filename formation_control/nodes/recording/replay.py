"""replay: publishes a recorded bag back onto its topics with the original timing.

Reads the bag with :mod:`formation_control.bag.reader` (a truncated bag up to its last complete
chunk) and publishes every message, still serialised, at its recorded log time scaled by
``rate`` (2.0 = twice as fast). With ``publish_clock:=true`` it also publishes ``/clock`` at each
message's log time (the recorded /clock is then not replayed), so nodes with
``use_sim_time:=true`` follow the bag's time. ``topics_regex`` selects topics. It waits
``start_delay`` wall seconds for subscribers to connect (with ``wait_for_subscribers:=true``
until every replayed topic has one), then exits 0 after the last message.

A timer callback publishes at most one message per replayed topic (what a subscriber takes in
one turn of its executor): a replay that falls behind its schedule on a busy machine catches up
at that pace instead of in one burst that overflows its subscribers' queues, and its last line
says the rate it reached.
"""
from __future__ import annotations

import math
import re
import time
from pathlib import Path
from typing import Any, Dict, List, Optional, Set, Tuple

from rclpy.clock import Clock as RclClock, ClockType
from rclpy.exceptions import InvalidTopicNameException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from formation_control.core.config import strict_yaml
from formation_control.core.time_mode import REALTIME
from formation_control.bag.reader import BagReadError, RawMessage, read_raw
from formation_control.core.options.replay_options import ReplayOptions
from formation_control.nodes.plumbing.messages import time_msg
from formation_control.nodes.plumbing.declared_options import NodeOptions, StartupError
from formation_control.nodes.plumbing.qos import (CLOCK_QOS, LATCHED_QOS, qos_monitoring,
                                                  with_monitoring)
from formation_control.nodes.recording.recorder import get_message
from formation_control.nodes.plumbing.runtime import run
from formation_control.core.topics import CLOCK_TOPIC

#: A replay below this share of the rate asked says so (WARN) at its end.
SLOW_SHARE = 0.8

REPLAY_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)


def _latched_topics(metadata: Optional[Dict[str, Any]]) -> Set[str]:
    """Topics whose recorded publishers were transient local (paths, configuration)."""
    latched = set()
    for entry in (metadata or {}).get('topics_with_message_count', []):
        meta = entry.get('topic_metadata', {})
        profiles = meta.get('offered_qos_profiles', [])
        if isinstance(profiles, str):
            try:
                profiles = strict_yaml.load(profiles) or []
            except strict_yaml.YamlRefused:
                profiles = []
        if any(str(p.get('durability')) in ('transient_local', '1') for p in profiles
               if isinstance(p, dict)):
            latched.add(meta.get('name'))
    return latched


class Replay(Node):
    """Publishes a bag's messages at their recorded times."""

    OPTIONS = ReplayOptions

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('replay', **kwargs)
        self.options = NodeOptions(self, self.OPTIONS)
        bag = self.options.now.bag
        self.rate = self.options.now.rate
        self.publish_clock = self.options.now.publish_clock
        pattern = re.compile(self.options.now.topics_regex)
        self.start_delay = self.options.now.start_delay
        self.wait_for_subscribers = self.options.now.wait_for_subscribers
        # offered like the nodes that recorded it, so that a realtime checker matches
        replay_qos = with_monitoring(REPLAY_QOS, *qos_monitoring(
            self.options.now.qos_deadline, self.options.now.qos_liveliness_lease, REALTIME))
        try:
            raw = read_raw(Path(bag))
        except BagReadError as exc:
            raise StartupError(f'bag = {bag!r}: {exc}') from exc
        if raw.truncated:
            self.get_logger().warning(f'bag truncated ({raw.reason}); replaying what is there')
        latched = _latched_topics(raw.metadata)
        self.publishers_: Dict[str, Any] = {}
        skipped: List[str] = []
        for topic, msgtype in sorted(raw.topic_types.items()):
            if not pattern.search(topic) or (self.publish_clock and topic == CLOCK_TOPIC):
                continue
            try:
                cls = get_message(msgtype)
                self.publishers_[topic] = self.create_publisher(
                    cls, topic, LATCHED_QOS if topic in latched else replay_qos)
            except (ImportError, AttributeError, ValueError):
                skipped.append(f'{topic} [{msgtype}]: message type not installed')
            except InvalidTopicNameException:
                skipped.append(f'{topic!r}: not a valid ROS topic name')
        # types per channel: a message of another type than its topic's publisher is not sent
        self.messages: List[RawMessage] = [m for m in raw.messages
                                           if m.topic in self.publishers_
                                           and m.msgtype == raw.topic_types[m.topic]]
        others = sum(1 for m in raw.messages if m.topic in self.publishers_) - len(self.messages)
        if others:
            skipped.append(f'{others} message(s) of another type than their topic\'s')
        if skipped:
            self.get_logger().warning(f'not replayed: {"; ".join(skipped)}')
        self.clock_pub = (self.create_publisher(Clock, CLOCK_TOPIC, CLOCK_QOS)
                          if self.publish_clock else None)
        self.index = 0
        self.done = not self.messages
        self.published = 0
        self.created = time.monotonic()
        self.wall_start: Optional[float] = None
        self.finished_at: Optional[float] = time.monotonic() if self.done else None
        self.create_timer(0.001, self._on_timer, clock=RclClock(clock_type=ClockType.STEADY_TIME))
        span = (self.messages[-1].log_time - self.messages[0].log_time) / 1e9 if \
            self.messages else 0.0
        self.get_logger().info(f'replaying {len(self.messages)} messages on '
                               f'{len(self.publishers_)} topics, {span:.2f} s of bag time at '
                               f'{self.rate:g}x from {bag}')

    def _on_timer(self) -> None:
        if self.done:
            return
        now = time.monotonic()
        if self.wall_start is None:
            if now - self.created < self.start_delay:
                return
            if self.wait_for_subscribers and any(
                    p.get_subscription_count() == 0 for p in self.publishers_.values()):
                return
            self.wall_start = now
        first = self.messages[0].log_time
        elapsed_ns = (now - self.wall_start) * self.rate * 1e9
        budget = len(self.publishers_)        # at most one a topic on average (the module)
        while budget > 0 and self.index < len(self.messages) and \
                self.messages[self.index].log_time - first <= elapsed_ns:
            budget -= 1
            m = self.messages[self.index]
            if self.clock_pub is not None:
                self.clock_pub.publish(Clock(clock=time_msg(m.log_time)))
            self.publishers_[m.topic].publish(m.data)
            self.index += 1
            self.published += 1
        if self.index >= len(self.messages):
            self.done = True
            self.finished_at = time.monotonic()
            wall = time.monotonic() - self.wall_start
            span = (self.messages[-1].log_time - first) / 1e9
            line, slow = completion_line(self.published, wall, span, self.rate)
            if slow:                                 # a finding: the rate asked was not kept
                self.get_logger().warning(line)
            else:
                self.get_logger().info(line)


def completion_line(published: int, wall: float, span: float, rate: float) -> Tuple[str, bool]:
    """The replay's last line: ``published`` messages of ``span`` [s] of bag time in ``wall``
    [s] at ``rate`` asked; True when it fell below SLOW_SHARE of that rate."""
    factor = span / wall if wall > 0 else math.inf
    reached = f' ({factor:.2f}x of the bag\'s time)' if wall > 0 else ''
    noun = 'message' if published == 1 else 'messages'
    line = f'replay complete: {published} {noun} in {wall:.2f} s{reached}'
    if factor >= SLOW_SHARE * rate:
        return line, False
    return (f'{line}: slower than the {rate:g}x asked (short of CPU, or more than one message '
            'a topic a millisecond)'), True


def finished(node: Replay, linger: float = 0.5) -> bool:
    """Done, and ``linger`` seconds given to the middleware to deliver the last messages."""
    return node.finished_at is not None and time.monotonic() - node.finished_at > linger


def main(args: Optional[List[str]] = None) -> None:
    run(Replay, args, until=finished)


if __name__ == '__main__':
    main()
