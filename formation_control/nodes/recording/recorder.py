"""recorder: writes a rosbag2 MCAP bag of the run, as ``ros2 bag record -s mcap`` would.

Subscribes serialized (``raw=True``: the CDR bytes go straight to the bag, nothing is
deserialised) to the topics named in ``topics`` or matching ``regex``, and picks up matching
topics that appear later (built beside the checker in one process, as the ``formation``
executable does, it takes the robots' odometry and commands from the checker's subscriptions
instead: each message is delivered to the process once). By default, with a params file,
exactly what the configured formation publishes (the leader's topics, every follower's odom,
cmd_vel and joint_states, /diagnostics, /clock), so nobody else's topics can fill its disk;
without one, everything under /formation, /robot*, /diagnostics and /clock. A full disk ends
the recording cleanly: the bag stays readable up to its last chunk, one error line says so,
the exit status is 1.
Log times are receive times; with ``log_time:=header`` (the default in lockstep) they are the
message's header stamp, and a topic that several processes write (TF) has each stamp's
messages in one order (bag.stamp_order), so a lockstep bag is the same on every run, whatever
the layout. SIGINT/SIGTERM close the bag
properly; a bag cut short by SIGKILL keeps every chunk flushed before it.
"""
from __future__ import annotations

import importlib
import re
import time
from functools import partial
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

from rclpy.clock import Clock as RclClock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from formation_control.bag.schemas import definition, UnknownMessageType
from formation_control.bag.stamp_order import StampOrder
from formation_control.bag.writer import BagError, BagWriter, qos_dict, run_custom_data
from formation_control.core.time_mode import time_mode
from formation_control.core.config.parser import SCHEMA
from formation_control.core.options.recorder_options import RecorderOptions
from formation_control.nodes.plumbing.cdr_readers import stamp_at
from formation_control.nodes.plumbing.messages import ClockNow
from formation_control.core.topics import formation_topics
from formation_control.nodes.plumbing.declared_options import (scenario_and_options, scenario_of,
                                                               StartupError)
from formation_control.nodes.plumbing.runtime import run

#: ``tap(topic, take)``: another subscription of the process hands each of ``topic``'s messages
#: (CDR bytes) to ``take``; returns the topic's type (``pkg/msg/Name``), or None when it cannot.
Tap = Callable[[str, Callable[[bytes], None]], Optional[str]]

DEFAULT_REGEX = r'^/(formation|robot[^/]*)(/.*)?$|^/diagnostics$|^/clock$'


def get_message(msgtype: str) -> Any:
    """The Python class of ``pkg/msg/Name`` (what rosidl_runtime_py.get_message does)."""
    package, kind, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{package}.{kind}'), name)


#: Types whose first field is a sequence of stamped messages: the first one's stamp sits after
#: the sequence length (TF and markers get their header stamp as log time too).
_STAMPED_SEQUENCES = ('tf2_msgs/msg/TFMessage', 'visualization_msgs/msg/MarkerArray')
#: Types that several of the formation's processes write on one topic (every robot's TF)
_MANY_WRITERS = ('tf2_msgs/msg/TFMessage',)


def scenario_values(node: Node) -> Dict[str, Any]:
    """The scenario parameters ``node`` was given (the unset ones left out)."""
    return {spec.name: node.get_parameter(spec.name).value for spec in SCHEMA
            if node.get_parameter(spec.name).type_ != Parameter.Type.NOT_SET}


def message_type(msgtype: str) -> Tuple[Any, str]:
    """The Python class and the ros2msg definition (with its dependencies) of ``pkg/msg/Name``;
    :class:`UnknownMessageType` when either cannot be had here."""
    try:
        return get_message(msgtype), definition(msgtype)[0]
    except UnknownMessageType:
        raise
    except (AttributeError, ModuleNotFoundError, ValueError) as exc:
        raise UnknownMessageType(f'unknown type {msgtype} ({exc.__class__.__name__})') from exc


def matching_qos(infos: Sequence[Any], depth: int) -> QoSProfile:
    """A subscription that matches every publisher in ``infos`` (topic endpoint infos) and
    gets what they offer: reliable unless one of them is best effort, transient local when all
    of them are (a latched topic), keep last ``depth``."""
    reliable = all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos)
    latched = bool(infos) and all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
                                  for i in infos)
    return QoSProfile(depth=depth,
                      reliability=(ReliabilityPolicy.RELIABLE if reliable
                                   else ReliabilityPolicy.BEST_EFFORT),
                      durability=(DurabilityPolicy.TRANSIENT_LOCAL if latched
                                  else DurabilityPolicy.VOLATILE))


def _stamp_offset(msgtype: str, msgdef: str) -> int:
    """Where the header stamp of a serialised message starts (after the 4-byte encapsulation):
    4 for a Header or Time first field, 8 for a sequence of stamped messages, 0 for none."""
    if msgtype in _STAMPED_SEQUENCES:
        return 8
    first = msgdef.strip().split('\n', 1)[0].split()
    return 4 if first and first[0] in ('std_msgs/Header', 'builtin_interfaces/Time') else 0


class Recorder(Node):
    """Records topics into a rosbag2 MCAP bag."""

    OPTIONS = RecorderOptions

    def __init__(self, tap: Optional[Tap] = None, **kwargs: Any) -> None:
        super().__init__('recorder', **kwargs)
        self.now_ns = ClockNow(self.get_clock())      # a message's receive time [ns]
        self.options = scenario_and_options(self, self.OPTIONS)
        output = self.options.now.output
        topics = self.options.now.topics
        regex = self.options.now.regex
        scenario = scenario_of(self) if scenario_values(self) else None
        if not topics and not regex and scenario is not None:
            topics = formation_topics(scenario.follower_names)
        self.regex = re.compile(regex or DEFAULT_REGEX)
        self.failed = ''
        compression = self.options.now.compression
        chunk_size = self.options.now.chunk_size
        max_size = self.options.now.max_bag_size
        max_duration = self.options.now.max_bag_duration
        self.log_time = self.options.now.log_time
        run_info = self.options.now.run_info
        self.topic_list: Optional[List[str]] = list(topics) if topics else None
        if self.log_time == 'auto':
            # a mode that logs header stamps, or a recorder on sim time from elsewhere
            header = (time_mode(self.options.now.time_mode).logs_header_time
                      or self.get_parameter('use_sim_time').value)
            self.log_time = 'header' if header else 'receive'
        try:
            self.bag = BagWriter(Path(output), compression, chunk_size, max_size, max_duration,
                                 custom_data=run_custom_data(scenario_values(self), run_info,
                                                             self.log_time))
        except (BagError, OSError) as exc:
            raise StartupError(f'output = {output!r}: {exc}') from exc
        # header log times (lockstep): a topic that several processes write (TF), each
        # stamp's messages in one order on every run (see bag.stamp_order)
        self.orders: Dict[str, StampOrder] = {}
        self.received: Dict[str, int] = {}
        self.use_header: Dict[str, int] = {}      # topic -> offset of its stamp, 0: none
        self.skipped: Dict[str, str] = {}
        #: topic -> its type, for the topics of the list taken through ``tap`` (in one process
        #: with the checker: its subscriptions, one_process.shared_subscriptions), from the
        #: start, before a publisher is seen
        self.tapped: Dict[str, str] = {}
        if tap is not None:
            for topic in self.topic_list or []:
                msgtype = tap(topic, partial(self._on_message, topic))
                if msgtype is not None:
                    self.tapped[topic] = msgtype
        self.wall_start = time.monotonic()
        self.create_timer(0.5, self._discover, clock=RclClock(clock_type=ClockType.STEADY_TIME))
        self._discover()
        self.get_logger().info(f'recording to {output} ({compression}, log time '
                               f'{self.log_time}); topics: '
                               f'{self.topic_list or self.regex.pattern}')

    def _wanted(self, topic: str) -> bool:
        if self.topic_list is not None:
            return topic in self.topic_list
        return bool(self.regex.search(topic))

    def _discover(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            if topic in self.received or topic in self.skipped or not self._wanted(topic):
                continue
            msgtype = self.tapped.get(topic, types[0])
            try:
                msg_class, msgdef = message_type(msgtype)
            except UnknownMessageType as exc:
                self.skipped[topic] = msgtype
                self.get_logger().warning(f'not recording {topic}: {exc}')
                continue
            infos = list(self.get_publishers_info_by_topic(topic))
            if not infos:
                # only subscribers so far (the checker's latched subscription to the reference
                # path): subscribe once a publisher says what it offers, or a latched topic
                # would get a volatile subscription and lose its one message
                continue
            self._open(topic, msgtype, msgdef, infos)
            if topic in self.tapped:
                continue
            self.create_subscription(msg_class, topic, partial(self._on_message, topic),
                                     matching_qos(infos, 1000), raw=True)
            self.get_logger().info(f'recording {topic} [{msgtype}]')

    def _open(self, topic: str, msgtype: str, msgdef: str, infos: List[Any]) -> None:
        """``topic`` into the bag, with the QoS its publishers ``infos`` offer."""
        offered = [self._qos(info.qos_profile) for info in infos]
        self.bag.add_topic(topic, msgtype, offered or None)
        self.received[topic] = 0
        self.use_header[topic] = (_stamp_offset(msgtype, msgdef)
                                  if self.log_time == 'header' else 0)
        if self.log_time == 'header' and msgtype in _MANY_WRITERS:
            self.orders[topic] = StampOrder()
        if topic in self.tapped:
            self.get_logger().info(f'recording {topic} [{msgtype}] from the checker\'s '
                                   'subscription')

    def _first_tapped(self, topic: str) -> None:
        """A tapped topic's first message came before the graph showed its publisher here."""
        msgtype = self.tapped[topic]
        self._open(topic, msgtype, message_type(msgtype)[1],
                   list(self.get_publishers_info_by_topic(topic)))

    @staticmethod
    def _qos(profile: QoSProfile) -> Dict[str, Any]:
        return qos_dict(profile.history.name.lower(), int(profile.depth),
                        profile.reliability.name.lower(), profile.durability.name.lower())

    def _on_message(self, topic: str, data: bytes) -> None:
        try:
            self.received[topic] += 1
        except KeyError:                  # tapped, and heard before it was discovered here
            self._first_tapped(topic)
            self.received[topic] += 1
        if self.failed:
            return
        offset = self.use_header[topic]
        timestamp = stamp_at(data, offset) if offset else -1
        if timestamp < 0:        # no header stamp, or a negative one (a foreign message)
            timestamp = self.now_ns()
        try:
            order = self.orders.get(topic)
            if order is None:
                self.bag.write(topic, timestamp, data)
                return
            for stamp, held in order.offer(timestamp, data):
                self.bag.write(topic, stamp, held)
        except OSError as exc:
            self._fail(exc)

    def _fail(self, exc: OSError) -> None:
        """The disk is full (or gone): stop writing, keep what is on disk readable."""
        self.failed = f'{exc.strerror or exc}'
        self.get_logger().error(f'recording stopped: cannot write the bag ({self.failed}); '
                                f'{self.bag.message_count} messages are in it, readable up to '
                                'its last complete chunk')
        try:
            self.bag.abandon()
        except OSError:
            pass

    def finish(self) -> int:
        """Close the bag and report received against written per topic."""
        if not self.failed:
            try:
                for topic, order in self.orders.items():
                    for stamp, held in order.drain():
                        self.bag.write(topic, stamp, held)
                self.bag.close()
            except OSError as exc:
                self._fail(exc)
        received = sum(self.received.values())
        written = self.bag.message_count
        self.get_logger().info(f'bag closed: {written} messages written, {received} received, '
                               f'{len(self.received)} topics in '
                               f'{time.monotonic() - self.wall_start:.1f} s'
                               + (f' (stopped early: {self.failed})' if self.failed else ''))
        return 0 if received == written and not self.failed else 1


def main(args: Optional[List[str]] = None) -> None:
    run(Recorder, args, exit_code=lambda node: node.finish())


if __name__ == '__main__':
    main()
