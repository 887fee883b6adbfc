"""foxglove_bridge: a Foxglove WebSocket server for the running graph (watch a run live).

``ros2 run formation_control foxglove_bridge --ros-args -p port:=8765``, then in Foxglove: Open
connection -> Foxglove WebSocket -> ``ws://localhost:8765``. Every topic of the graph (or those
matching ``topics_regex``) is advertised with its ros2msg schema and forwarded as the CDR bytes
it arrived in (subscribed serialized: nothing is deserialised); topics that appear later are
picked up within ``discovery_period``, and so are changes of a topic's publishers: the
subscription follows what they offer (a topic first seen with a subscriber only, then
published transient local, becomes latched). A transient-local topic (the reference path,
/tf_static) keeps its last messages (one per distinct message, at most ``latched_depth``) and
gives them to every client that subscribes later, as a latched topic should. One process; a
slow client costs bounded memory (the server keeps at most ``message_backlog`` messages for it
and drops the oldest). A client may publish the leader's goals, and nothing else
(:data:`CLIENT_TOPICS`: Foxglove's publish panel, its 3D panel's pose tool): they reach the
graph as the CDR the client sent, and the leader checks them as any goal. Made with
foxglove-sdk (PyPI).
"""
from __future__ import annotations

from functools import partial
import re
import threading
import time
from collections import OrderedDict
from typing import Any, Dict, List, Optional, Tuple

import foxglove
from foxglove import Channel, Schema
from foxglove.websocket import Capability, ChannelView, Client, ClientChannel, ServerListener
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from rclpy.clock import Clock as RclClock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy

from formation_control.bag.schemas import UnknownMessageType
from formation_control.core.options.bridge_options import BridgeOptions
from formation_control.nodes.plumbing.declared_options import NodeOptions, StartupError
from formation_control.nodes.recording.recorder import matching_qos, message_type
from formation_control.core.topics import GOAL_PATH_TOPIC, GOAL_POSE_TOPIC
from formation_control.nodes.plumbing.qos import GOAL_QOS
from formation_control.nodes.plumbing.runtime import run


#: What a client may publish (Foxglove's publish panel, the 3D panel's pose tool): the goals
#: of the formation's leader, by topic, with their type. Nothing else reaches the graph.
CLIENT_TOPICS = {GOAL_POSE_TOPIC: PoseStamped, GOAL_PATH_TOPIC: Path}


class _Latched(ServerListener):
    """Hands a client that subscribes to a transient-local topic its kept messages, and
    forwards what a client publishes on :data:`CLIENT_TOPICS` (CDR) to the graph."""

    def __init__(self, bridge: 'FoxgloveBridge') -> None:
        self.bridge = bridge

    def on_subscribe(self, client: Client, channel: ChannelView) -> None:
        self.bridge.replay_latched(channel.topic)

    def on_client_advertise(self, client: Client, channel: ClientChannel) -> None:
        self.bridge.client_advertised(client.id, channel.id, channel.topic, channel.encoding,
                                      channel.schema_name)

    def on_client_unadvertise(self, client: Client, client_channel_id: int) -> None:
        self.bridge.client_channels.pop((client.id, client_channel_id), None)

    def on_message_data(self, client: Client, client_channel_id: int, data: bytes) -> None:
        self.bridge.client_message(client.id, client_channel_id, data)


class FoxgloveBridge(Node):
    """The graph's topics on a Foxglove WebSocket server."""

    OPTIONS = BridgeOptions

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('foxglove_bridge', **kwargs)
        self.options = NodeOptions(self, self.OPTIONS)
        port = self.options.now.port
        address = self.options.now.address
        self.pattern = re.compile(self.options.now.topics_regex)
        period = self.options.now.discovery_period
        self.latched_depth = self.options.now.latched_depth
        backlog = self.options.now.message_backlog
        self.channels: Dict[str, Channel] = {}
        self.types: Dict[str, Any] = {}
        self.skipped: Dict[str, str] = {}
        self.latched: Dict[str, 'OrderedDict[bytes, int]'] = {}
        #: per topic: its subscription, the (durability, reliability) it has, and the
        #: publishers it was chosen for
        self.subscribed: Dict[str, Tuple[Any, Tuple[Any, Any], Tuple[Any, ...]]] = {}
        self.lock = threading.Lock()
        self.forwarded = 0
        #: (client, its channel) -> the ROS publisher its messages go to
        self.client_channels: Dict[Tuple[int, int], Any] = {}
        self.client_publishers = {topic: self.create_publisher(kind, topic, GOAL_QOS)
                                  for topic, kind in CLIENT_TOPICS.items()}
        self.from_clients = 0
        try:
            self.server = foxglove.start_server(
                name='formation_control', host=address, port=int(port),
                capabilities=[Capability.Time, Capability.ClientPublish],
                supported_encodings=['cdr'],
                server_listener=_Latched(self), message_backlog_size=int(backlog))
        except Exception as exc:   # the port is taken, the address is not ours
            raise StartupError(f'port = {port}, address = {address!r}: cannot listen '
                               f'({exc})') from exc
        self.port = self.server.port
        self.create_timer(period, self._discover,
                          clock=RclClock(clock_type=ClockType.STEADY_TIME))
        self._discover()
        self.get_logger().info(f'Foxglove WebSocket server on ws://{address}:{self.port} '
                               f'(topics matching {self.pattern.pattern!r})')

    def client_advertised(self, client: int, channel: int, topic: str, encoding: str,
                          schema: str) -> None:
        """A client will publish on ``topic``: forwarded when it is a goal topic in CDR."""
        expected = CLIENT_TOPICS.get(topic)
        if expected is None or encoding != 'cdr':
            self.get_logger().warning(
                f'not forwarding what a Foxglove client publishes on {topic} ({encoding}, '
                f'{schema}): clients may publish only {", ".join(CLIENT_TOPICS)} in cdr')
            return
        self.client_channels[(client, channel)] = self.client_publishers[topic]
        self.get_logger().info(f'a Foxglove client publishes on {topic}')

    def client_message(self, client: int, channel: int, data: bytes) -> None:
        """A client's message: its CDR published on the graph as it came (the leader
        checks it as any goal)."""
        publisher = self.client_channels.get((client, channel))
        if publisher is not None:
            publisher.publish(bytes(data))
            self.from_clients += 1

    def _discover(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            if topic in self.channels:
                self._follow(topic)
                continue
            if topic in self.skipped or not self.pattern.search(topic):
                continue
            msgtype = types[0]
            try:
                msg_class, msgdef = message_type(msgtype)
            except UnknownMessageType as exc:
                self.skipped[topic] = msgtype
                self.get_logger().warning(f'not forwarding {topic}: {exc}')
                continue
            self.channels[topic] = Channel(
                topic, message_encoding='cdr',
                schema=Schema(name=msgtype, encoding='ros2msg', data=msgdef.encode()))
            self.types[topic] = msg_class
            latched = self._subscribe(topic)
            self.get_logger().info(f'advertising {topic} [{msgtype}]'
                                   + (' (latched)' if latched else ''))

    def _subscribe(self, topic: str) -> bool:
        """Subscribe to ``topic`` with what its publishers now offer (reliable unless one is
        best effort, transient local when all are); whether it is latched."""
        infos = list(self.get_publishers_info_by_topic(topic))
        qos = matching_qos(infos, 100)
        latched = bool(qos.durability == DurabilityPolicy.TRANSIENT_LOCAL)
        if latched:
            qos.depth = self.latched_depth
            self.latched.setdefault(topic, OrderedDict())
        else:
            self.latched.pop(topic, None)
        subscription = self.create_subscription(self.types[topic], topic,
                                                partial(self._forward, topic), qos, raw=True)
        self.subscribed[topic] = (subscription, (qos.durability, qos.reliability),
                                  _publishers_key(infos))
        return latched

    def _follow(self, topic: str) -> None:
        """A known topic: when its publishers changed and offer another durability or
        reliability, subscribe again with it (the bridge follows the graph)."""
        subscription, policies, publishers = self.subscribed[topic]
        infos = list(self.get_publishers_info_by_topic(topic))
        key = _publishers_key(infos)
        if key == publishers:
            return
        qos = matching_qos(infos, 100)
        if not infos or (qos.durability, qos.reliability) == policies:
            # the same QoS, or nobody left to match: the subscription (and what a latched
            # topic kept, for a client that comes after the run) stays
            self.subscribed[topic] = (subscription, policies, key)
            return
        self.destroy_subscription(subscription)
        latched = self._subscribe(topic)
        self.get_logger().info(f'{topic}: its publishers changed, now '
                               + ('latched (transient local)' if latched else 'volatile')
                               + f', {qos.reliability.name.lower()}')

    def _forward(self, topic: str, data: bytes) -> None:
        data = bytes(data)
        now = time.time_ns()
        kept = self.latched.get(topic)
        if kept is not None:
            with self.lock:
                kept.pop(data, None)
                kept[data] = now
                while len(kept) > self.latched_depth:
                    kept.popitem(last=False)
        self.channels[topic].log(data, log_time=now)
        self.forwarded += 1

    def replay_latched(self, topic: str) -> None:
        """A client subscribed: give it the kept messages of a transient-local topic."""
        kept = self.latched.get(topic)
        if not kept:
            return
        with self.lock:
            messages = list(kept.items())
        for data, stamp in messages:
            self.channels[topic].log(data, log_time=stamp)

    def finish(self) -> int:
        """Stop the server; report what was forwarded."""
        self.server.stop()
        self.get_logger().info(f'stopped: {self.forwarded} messages forwarded on '
                               f'{len(self.channels)} topics')
        return 0


def _publishers_key(infos: List[Any]) -> Tuple[Any, ...]:
    """Who publishes a topic, with what durability and reliability (a change of it is a
    reason to look at the topic's QoS again)."""
    return tuple(sorted((i.node_namespace, i.node_name, int(i.qos_profile.durability),
                         int(i.qos_profile.reliability)) for i in infos))


def main(args: Optional[List[str]] = None) -> None:
    run(FoxgloveBridge, args, exit_code=lambda node: node.finish())


if __name__ == '__main__':
    main()
