"""Reading a recorded run: a rosbag2 directory (or a lone ``.mcap``) into numpy arrays per robot.

Every MCAP file is read record by record, each chunk on its own with its CRC checked (the
``mcap`` library's record parser): a corrupt chunk loses only its own messages, a bag cut short
(no ``metadata.yaml``, or an MCAP file without its footer, as SIGKILL or a full disk leaves it)
keeps everything up to its last complete chunk, and :attr:`Bag.truncated` says what was lost.
Messages of a type neither the bag's schemas nor the Jazzy typestore can decode are counted
and skipped (:attr:`Bag.skipped`), never fatal.

Topics understood: ``/formation/leader/odom`` and ``/formation/leader/
cmd_vel`` for the leader, ``/<robot>/odom``, ``/<robot>/cmd_vel`` (TwistStamped or Twist) and
``/<robot>/joint_states`` (applied wheel speeds) and ``/<robot>/wheel_commands`` (commanded ones)
for each follower, ``/diagnostics``. Times are header stamps in seconds
(receive time for unstamped messages).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional

import numpy as np
from rosbags.typesys.store import Typestore

from formation_control.bag.container import (BagReadError, MAX_CHUNK_BYTES, MAX_CHUNK_RATIO,
                                             MCAP_MAGIC, RawMessage, bag_files, custom_data_of,
                                             mcap_complete, read_raw)
from formation_control.bag.decoding import (EXPECTED_TYPES, _decoder, _expected, _skipped_topics,
                                            _undecodable, deserialize, iter_decoded)
from formation_control.bag.tracks import (CMD_FIELDS, DiagnosticSample, LEADER, ODOM_FIELDS,
                                          RobotTrack, SPIKE_DISTANCE, STAMP_MARGIN, TfPlacement,
                                          WHEEL_FIELDS, _LEADER_TOPICS, _Tracks, _robot_topic)
from formation_control.core.topics import (DIAGNOSTICS_TOPIC, REFERENCE_PATH_TOPIC,
                                           TF_STATIC_TOPIC, TF_TOPIC)


#: What the bag package offers (the container, decoding and tracks modules hold the parts).
__all__ = ['Bag', 'BagReadError', 'CMD_FIELDS', 'DiagnosticSample', 'EXPECTED_TYPES', 'LEADER',
           'MAX_CHUNK_BYTES', 'MAX_CHUNK_RATIO', 'MCAP_MAGIC', 'ODOM_FIELDS', 'RawMessage',
           'RobotTrack', 'SPIKE_DISTANCE', 'STAMP_MARGIN', 'TfPlacement', 'TopicSummary',
           'WHEEL_FIELDS', 'bag_files', 'custom_data_of', 'deserialize', 'iter_decoded',
           'mcap_complete', 'read_bag', 'read_raw']


@dataclass(frozen=True)
class TopicSummary:
    """A topic as the bag lists it."""

    name: str
    msgtype: str
    count: int


@dataclass
class Bag:
    """A recorded run, read."""

    path: Path
    topics: Dict[str, TopicSummary]
    robots: Dict[str, RobotTrack]
    diagnostics: List[DiagnosticSample]
    truncated: bool
    truncation_reason: str
    skipped: Dict[str, str] = field(default_factory=dict)   # topic -> why
    metadata: Optional[Dict[str, Any]] = None
    #: the leader's t = 0 [s]: the stamp of /formation/reference_path (None if not recorded)
    reference_start: Optional[float] = None
    #: the reference path x_d over one lap as recorded (N x 2, [m]; empty if not recorded)
    reference_path: np.ndarray = field(default_factory=lambda: np.empty((0, 2)))
    #: the writer's custom data (metadata.yaml, else the rosbag2 record of the first file)
    custom_data: Dict[str, str] = field(default_factory=dict)
    #: recorded messages not used as data, by topic and reason (the nodes' own input checks)
    refused: Dict[str, Dict[str, int]] = field(default_factory=dict)
    #: messages dropped because an earlier one of the same topic had their stamp (first wins)
    repeated: Dict[str, int] = field(default_factory=dict)
    #: the plans of a reference through goals, in the order recorded: (t [s], x, y [m]) per
    #: pose, each pose stamped with when x_d is there (a replanned reference: each from when
    #: it was made)
    reference_plans: List[np.ndarray] = field(default_factory=list)
    #: stamps with messages that disagree (a second message of a stamp that is not the
    #: first's resend: a forgery, or two publishers), by topic; the first of each is used
    conflicts: Dict[str, int] = field(default_factory=dict)

    @property
    def ignored_count(self) -> int:
        """How many recorded messages were not used as data (see :attr:`refused`)."""
        return sum(sum(reasons.values()) for reasons in self.refused.values())

    def refusal_lines(self) -> List[str]:
        """One line per topic with refused messages: how many, and why."""
        return [f'{topic}: {sum(reasons.values())} recorded message(s) ignored ('
                + ', '.join(f'{n} {why}' for why, n in sorted(reasons.items())) + ')'
                for topic, reasons in sorted(self.refused.items())]

    def thin_lines(self) -> List[str]:
        """A line per topic where repeated stamps left under half of the messages, and one
        per topic with conflicting messages of one stamp, whatever their share."""
        out = [f'{topic}: {n} stamp(s) with messages that disagree (two publishers, or a '
               'forged one): the first recorded of each is used'
               for topic, n in sorted(self.conflicts.items())]
        for topic, dropped in sorted(self.repeated.items()):
            total = self.topics[topic].count if topic in self.topics else dropped
            if total and dropped * 2 > total:
                out.append(f'{topic}: {dropped} of {total} messages repeat an earlier stamp: '
                           f'only {total - dropped} sample(s) of it are used')
        return out

    @property
    def followers(self) -> List[str]:
        """Robot names other than the leader, sorted."""
        return sorted(n for n in self.robots if n != LEADER)


def read_bag(path: Path, progress: Optional[Callable[[int, int], None]] = None,
             placement: Optional[TfPlacement] = None) -> Bag:
    """Read a bag directory or a lone ``.mcap`` into per-robot arrays (see :class:`RobotTrack`).

    ``progress(done, total)`` is called as messages are decoded (about every 2 %) when given.
    With ``placement`` the followers' poses come through the recorded TF tree
    (:class:`TfPlacement`); an odometry message it cannot place is refused and counted.
    Raises :class:`BagReadError` when the path is not a readable bag at all.
    """
    path = Path(path)
    raw = read_raw(path)
    store, failed = _decoder(raw.msgdefs)
    skipped = _skipped_topics(raw, store, failed)
    counts: Dict[str, int] = {t: 0 for t in raw.topic_types}
    tracks = _Tracks(placement)
    total = len(raw.messages)
    every = max(1, total // 50)
    for n, m in enumerate(raw.messages):
        if progress is not None and n % every == 0:
            progress(n, total)
        counts[m.topic] = counts.get(m.topic, 0) + 1
        if tracks.placer is not None and m.topic in (TF_TOPIC, TF_STATIC_TOPIC):
            _take_transforms(tracks, store, m, failed)
            continue
        named, kind = _robot_topic(m.topic)
        if named is None and m.topic not in (DIAGNOSTICS_TOPIC, REFERENCE_PATH_TOPIC):
            continue
        why = ('a robot may not be named leader (the virtual leader\'s name)'
               if named == LEADER and m.topic not in _LEADER_TOPICS else None)
        why = why or _expected(m.topic, kind, m.msgtype) or _undecodable(m.msgtype, store,
                                                                         failed)
        if why is None:
            try:
                why = tracks.add(m, deserialize(store, m.data, m.msgtype), named or '', kind)
            except Exception:  # noqa: BLE001 - one corrupt message: counted, the rest read
                why = 'undecodable'
        if why is not None:
            tracks.refuse(m.topic, why)
    if progress is not None:
        progress(total, total)
    topics = {t: TopicSummary(t, raw.topic_types[t], counts.get(t, 0)) for t in raw.topic_types}
    robots = tracks.robots()
    if (tracks.span is not None and tracks.reference_start is not None
            and not tracks.span[0] <= tracks.reference_start <= tracks.span[1]):
        tracks.refuse(REFERENCE_PATH_TOPIC, "stamp outside the run's span: not taken as t = 0")
        tracks.reference_start = None
    return Bag(path, topics, robots, tracks.diagnostics, raw.truncated, raw.reason,
               skipped, raw.metadata, tracks.reference_start, tracks.reference_path,
               custom_data_of(raw), tracks.refused, tracks.repeated, tracks.reference_plans,
               tracks.conflicts)


def _take_transforms(tracks: _Tracks, store: Typestore, m: RawMessage,
                     failed: Dict[str, str]) -> None:
    """A recorded /tf or /tf_static message into the placer's tree (a bad one counted)."""
    assert tracks.placer is not None
    why = _undecodable(m.msgtype, store, failed)
    if why is None and not m.msgtype.endswith('TFMessage'):
        why = f'of type {m.msgtype}, not tf2_msgs/msg/TFMessage'
    if why is None:
        try:
            for problem in tracks.placer.take(deserialize(store, m.data, m.msgtype),
                                              m.topic == TF_STATIC_TOPIC):
                tracks.refuse(m.topic, f'transform refused: {problem}')
        except Exception:  # noqa: BLE001 - one corrupt message: counted, the rest read
            why = 'undecodable'
    if why is not None:
        tracks.refuse(m.topic, why)
