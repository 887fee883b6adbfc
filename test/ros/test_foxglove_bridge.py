"""foxglove_bridge against a realtime run, with a real WebSocket client speaking the Foxglove
protocol: what it advertises (every topic, ros2msg schemas), what it delivers (the CDR as
published), topics that appear later, latched topics for a late client."""
from __future__ import annotations

import asyncio
import json
import struct
import threading
import time

import pytest
import rclpy
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry, Path
from rclpy.executors import SingleThreadedExecutor
from rclpy.serialization import deserialize_message
from std_msgs.msg import String

from formation_control.nodes.follower.follower_controller import FollowerController
from formation_control.nodes.live.foxglove_bridge import FoxgloveBridge
from formation_control.nodes.robot_sim.robot_sim import RobotSim
from formation_control.nodes.leader.virtual_leader import VirtualLeader
from ros_helpers import destroy, new_context, overrides

websockets = pytest.importorskip('websockets')


class Client:
    """A Foxglove WebSocket client in a thread of its own."""

    def __init__(self, url):
        self.url = url
        self.channels = {}           # topic -> advertised channel
        self.messages = {}           # topic -> [payload bytes]
        self.subs = {}               # subscription id -> topic
        self.want = []
        self.protocol = None
        self.loop = asyncio.new_event_loop()
        self.thread = threading.Thread(target=self.loop.run_forever, daemon=True)
        self.thread.start()
        self.ws = asyncio.run_coroutine_threadsafe(self._connect(), self.loop).result(10)
        asyncio.run_coroutine_threadsafe(self._read(), self.loop)

    async def _connect(self):
        ws = await websockets.connect(self.url, subprotocols=['foxglove.sdk.v1',
                                                              'foxglove.websocket.v1'])
        self.protocol = ws.subprotocol
        return ws

    async def _read(self):
        async for frame in self.ws:
            if isinstance(frame, str):
                msg = json.loads(frame)
                if msg['op'] == 'advertise':
                    for ch in msg['channels']:
                        self.channels[ch['topic']] = ch
            elif frame[0] == 1:                      # message data
                sub, _stamp = struct.unpack_from('<IQ', frame, 1)
                self.messages.setdefault(self.subs[sub], []).append(frame[13:])

    def subscribe(self, topic):
        sub = len(self.subs) + 1
        self.subs[sub] = topic
        request = {'op': 'subscribe', 'subscriptions': [
            {'id': sub, 'channelId': self.channels[topic]['id']}]}
        asyncio.run_coroutine_threadsafe(self.ws.send(json.dumps(request)), self.loop).result(5)

    def close(self):
        asyncio.run_coroutine_threadsafe(self.ws.close(), self.loop).result(5)
        self.loop.call_soon_threadsafe(self.loop.stop)
        self.thread.join(5)


def _spin_until(executor, done, timeout):
    deadline = time.monotonic() + timeout
    while not done() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.01)
    return done()


def test_bridge_advertises_and_forwards_a_realtime_run(root):
    ctx = new_context()
    config = root / 'config' / 'example2_pentagon.yaml'
    params = overrides(config, time_mode='realtime')
    nodes = [VirtualLeader(context=ctx, parameter_overrides=params),
             RobotSim(context=ctx, namespace='/robot1', parameter_overrides=params),
             FollowerController(context=ctx, namespace='/robot1', parameter_overrides=params)]
    bridge = FoxgloveBridge(context=ctx, parameter_overrides=[
        rclpy.parameter.Parameter('port', value=0),
        rclpy.parameter.Parameter('discovery_period', value=0.2)])
    executor = SingleThreadedExecutor(context=ctx)
    for node in nodes + [bridge]:
        executor.add_node(node)
    client = None
    late = None
    extra = rclpy.create_node('later', context=ctx)
    try:
        assert _spin_until(executor, lambda: '/robot1/odom' in bridge.channels
                           and '/tf_static' in bridge.channels
                           and '/formation/reference_path' in bridge.channels, 10.0)
        client = Client(f'ws://127.0.0.1:{bridge.port}')
        assert _spin_until(executor, lambda: '/robot1/odom' in client.channels, 5.0)
        odom = client.channels['/robot1/odom']
        assert odom['encoding'] == 'cdr' and odom['schemaName'] == 'nav_msgs/msg/Odometry'
        assert odom['schemaEncoding'] == 'ros2msg'
        assert 'geometry_msgs/PoseWithCovariance pose' in odom['schema']
        assert client.channels['/tf']['schemaName'] == 'tf2_msgs/msg/TFMessage'
        client.subscribe('/robot1/odom')
        client.subscribe('/formation/leader_pose')
        assert _spin_until(executor, lambda: len(client.messages.get('/robot1/odom', [])) > 20
                           and len(client.messages.get('/formation/leader_pose', [])) > 20,
                           10.0)
        # the CDR as published: rclpy reads it back
        msg = deserialize_message(client.messages['/robot1/odom'][-1], Odometry)
        assert msg.header.frame_id == 'robot1/odom' and msg.child_frame_id == 'robot1/base_link'
        pose = deserialize_message(client.messages['/formation/leader_pose'][-1], PoseStamped)
        assert pose.header.frame_id == 'world'
        # a topic that appears later is advertised
        pub = extra.create_publisher(String, '/operator/notes', 10)
        executor.add_node(extra)
        assert _spin_until(executor, lambda: '/operator/notes' in client.channels, 5.0)
        pub.publish(String(data='hello'))
        # a late client gets the latched reference path and /tf_static
        late = Client(f'ws://127.0.0.1:{bridge.port}')
        assert _spin_until(executor, lambda: '/formation/reference_path' in late.channels, 5.0)
        late.subscribe('/formation/reference_path')
        late.subscribe('/tf_static')
        assert _spin_until(executor, lambda: late.messages.get('/formation/reference_path')
                           and late.messages.get('/tf_static'), 5.0)
        path = deserialize_message(late.messages['/formation/reference_path'][0], Path)
        assert len(path.poses) == 400
    finally:
        for c in (client, late):
            if c is not None:
                c.close()
        bridge.finish()
        destroy(executor, nodes + [bridge, extra])
        rclpy.shutdown(context=ctx)


def test_a_client_publishes_goals_and_nothing_else(root):
    """Foxglove's publish panel: a goal advertised in CDR on /formation/goal_pose reaches the
    graph as sent; a client channel on a robot's cmd_vel is not forwarded."""
    from geometry_msgs.msg import TwistStamped
    from rclpy.serialization import serialize_message
    ctx = new_context()
    bridge = FoxgloveBridge(context=ctx, parameter_overrides=[
        rclpy.parameter.Parameter('port', value=0)])
    probe = rclpy.create_node('leader_stand_in', context=ctx)
    goals, commands = [], []
    probe.create_subscription(PoseStamped, '/formation/goal_pose', goals.append, 10)
    probe.create_subscription(TwistStamped, '/robot1/cmd_vel', commands.append, 10)
    executor = SingleThreadedExecutor(context=ctx)
    for node in (bridge, probe):
        executor.add_node(node)
    client = Client(f'ws://127.0.0.1:{bridge.port}')
    try:
        advertise = {'op': 'advertise', 'channels': [
            {'id': 7, 'topic': '/formation/goal_pose', 'encoding': 'cdr',
             'schemaName': 'geometry_msgs/msg/PoseStamped'},
            {'id': 8, 'topic': '/robot1/cmd_vel', 'encoding': 'cdr',
             'schemaName': 'geometry_msgs/msg/TwistStamped'}]}
        send = client.ws.send
        asyncio.run_coroutine_threadsafe(send(json.dumps(advertise)), client.loop).result(5)
        goal = PoseStamped()
        goal.header.frame_id = 'world'
        goal.pose.position.x, goal.pose.position.y = 3.0, -1.5
        twist = TwistStamped()
        twist.twist.angular.z = 100.0
        assert _spin_until(executor, lambda: len(bridge.client_channels) == 1, 5.0)
        for channel, msg in ((7, goal), (8, twist)):
            frame = struct.pack('<BI', 1, channel) + serialize_message(msg)
            asyncio.run_coroutine_threadsafe(send(frame), client.loop).result(5)
        assert _spin_until(executor, lambda: goals, 5.0)
        _spin_until(executor, lambda: False, 0.3)
        assert goals[0].pose.position.x == 3.0 and goals[0].header.frame_id == 'world'
        assert commands == [] and bridge.from_clients == 1
    finally:
        client.close()
        bridge.finish()
        destroy(executor, (bridge, probe))
        rclpy.shutdown(context=ctx)


@pytest.mark.parametrize('subscriber_first', [True, False])
def test_a_topic_that_becomes_latched_is_replayed_to_a_late_client(subscriber_first):
    """The bridge follows the graph: the reference path's topic first seen with a subscriber
    only (the checker starts before the leader) becomes latched once a transient-local
    publisher comes, and a client that connects later gets the path; the same with the
    publisher there first."""
    from rclpy.qos import DurabilityPolicy, QoSProfile
    ctx = new_context()
    bridge = FoxgloveBridge(context=ctx, parameter_overrides=[
        rclpy.parameter.Parameter('port', value=0),
        rclpy.parameter.Parameter('discovery_period', value=0.1)])
    other = rclpy.create_node('other', context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(bridge)
    executor.add_node(other)
    latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    topic = '/formation/reference_path'
    client = None
    try:
        if subscriber_first:
            other.create_subscription(Path, topic, lambda _m: None, latched)
            assert _spin_until(executor, lambda: topic in bridge.channels, 5.0)
            assert topic not in bridge.latched               # no publisher: volatile
        publisher = other.create_publisher(Path, topic, latched)
        sent = Path()
        sent.header.frame_id = 'world'
        sent.poses = [PoseStamped() for _ in range(7)]
        publisher.publish(sent)
        assert _spin_until(executor, lambda: bool(bridge.latched.get(topic)), 5.0)
        for _ in range(30):                                  # 3 s of a run go by
            executor.spin_once(timeout_sec=0.1)
        client = Client(f'ws://127.0.0.1:{bridge.port}')
        assert _spin_until(executor, lambda: topic in client.channels, 5.0)
        client.subscribe(topic)
        assert _spin_until(executor, lambda: client.messages.get(topic), 5.0)
        path = deserialize_message(client.messages[topic][0], Path)
        assert len(path.poses) == 7 and path.header.frame_id == 'world'
    finally:
        if client is not None:
            client.close()
        bridge.finish()
        destroy(executor, [bridge, other])
        rclpy.shutdown(context=ctx)
