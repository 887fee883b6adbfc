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

import io
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Dict, Iterator, List, Optional, Tuple

import numpy as np
from mcap.exceptions import EndOfFile
from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from rosbags.typesys import get_types_from_msg
from rosbags.typesys.store import Typestore

from formation_control.core.config import strict_yaml
from formation_control.core.inputs.received import pose_problem, stamp_problem
from formation_control.core.inputs.stamps import NS_PER_S, stamp_seconds, to_ns, yaw_of
from formation_control.core.inputs.tf_buffer import (robot_frame, TransformBuffer,
                                                     TransformUnavailable)
from formation_control.bag.schemas import typestore

MCAP_MAGIC = b'\x89MCAP0\r\n'
#: Largest metadata.yaml read [bytes] (a recorder's is a few kB).
MAX_METADATA_BYTES = 16 << 20
LEADER = 'leader'
REFERENCE_PATH = '/formation/reference_path'
_SEPARATOR = re.compile(r'^=+\s*$', re.MULTILINE)
_ROBOT_TOPIC = re.compile(
    r'^/(?P<robot>[^/]+)/(?P<kind>odom|cmd_vel|joint_states|wheel_commands)$')
_LEADER_TOPICS = {'/formation/leader/odom': 'odom', '/formation/leader/cmd_vel': 'cmd_vel'}


class BagReadError(Exception):
    """The path is not a readable bag (missing, not MCAP, corrupt beyond its first record)."""


@dataclass(frozen=True)
class RawMessage:
    """One recorded message, still CDR-serialised."""

    topic: str
    msgtype: str
    log_time: int          # ns
    data: bytes


@dataclass
class RobotTrack:
    """Everything recorded about one robot, as arrays in time order.

    ``t`` [s], ``x``, ``y`` [m], ``theta`` [rad, wrapped] and the applied twist ``v`` [m/s],
    ``omega`` [rad/s] come from its odometry; ``cmd_t``, ``v_cmd``, ``omega_cmd`` from its
    ``cmd_vel`` (before the wheel clamp); ``wheel_t`` and the wheel speeds [rad/s] (applied and
    commanded) from ``joint_states``.
    """

    name: str
    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    theta: np.ndarray
    v: np.ndarray
    omega: np.ndarray
    cmd_t: np.ndarray
    v_cmd: np.ndarray
    omega_cmd: np.ndarray
    wheel_t: np.ndarray
    wheel_right: np.ndarray
    wheel_left: np.ndarray
    wheel_right_cmd: np.ndarray
    wheel_left_cmd: np.ndarray


@dataclass(frozen=True)
class DiagnosticSample:
    """One status of one /diagnostics message."""

    t: float
    name: str
    level: int
    message: str
    values: Dict[str, str]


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


# --- locating the files -------------------------------------------------------------------------
def bag_files(path: Path) -> Tuple[List[Path], Optional[Dict[str, Any]]]:
    """The MCAP files of a bag (in order) and its metadata.yaml content (None when absent)."""
    path = Path(path)
    if not path.exists():
        raise BagReadError(f'{path}: no such file or directory')
    if path.is_file():
        if path.suffix != '.mcap':
            raise BagReadError(f'{path}: not an .mcap file or a bag directory')
        return [path], None
    meta_path = path / 'metadata.yaml'
    metadata = None
    if meta_path.is_file():
        try:
            if meta_path.stat().st_size > MAX_METADATA_BYTES:
                raise ValueError(f'larger than {MAX_METADATA_BYTES >> 20} MiB')
            metadata = strict_yaml.load(meta_path.read_text())['rosbag2_bagfile_information']
            names = metadata.get('relative_file_paths', [])
            if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
                raise TypeError('relative_file_paths is not a list of file names')
        except RecursionError:
            raise BagReadError(f'{meta_path}: not rosbag2 metadata (nested too deeply)') from None
        except (KeyError, TypeError, AttributeError, UnicodeDecodeError, OSError,
                ValueError) as exc:
            why = ' '.join(str(exc).split())[:200]
            raise BagReadError(f'{meta_path}: not rosbag2 metadata ({why})') from None
        files = [path / name for name in names]
        inside = path.resolve()
        for f in files:
            if inside not in f.resolve().parents:
                raise BagReadError(f'{meta_path}: lists {f.name!r}, a file outside the bag '
                                   'directory: refused')
    else:
        files = sorted(path.glob('*.mcap'), key=_file_index)
    if not files:
        raise BagReadError(f'{path}: no .mcap file in the bag directory')
    return files, metadata


def _file_index(path: Path) -> Tuple[int, str]:
    match = re.search(r'_(\d+)\.mcap$', path.name)
    return (int(match.group(1)) if match else -1, path.name)


def mcap_complete(path: Path) -> bool:
    """True when the file starts and ends with the MCAP magic (a writer closed it)."""
    size = path.stat().st_size
    if size < 2 * len(MCAP_MAGIC):
        return False
    with path.open('rb') as f:
        head = f.read(len(MCAP_MAGIC))
        f.seek(-len(MCAP_MAGIC), 2)
        tail = f.read(len(MCAP_MAGIC))
    return head == MCAP_MAGIC and tail == MCAP_MAGIC


# --- raw messages --------------------------------------------------------------------------------
@dataclass
class _RawBag:
    messages: List[RawMessage]
    msgdefs: Dict[str, str]         # msgtype -> ros2msg text from the bag
    topic_types: Dict[str, str]
    truncated: bool
    reason: str
    metadata: Optional[Dict[str, Any]]
    #: the ``rosbag2`` metadata records of the files (their serialized_metadata, parsed)
    records: List[Dict[str, Any]] = field(default_factory=list)


def read_raw(path: Path) -> _RawBag:
    """Every message of the bag, serialised, in log-time order."""
    files, metadata = bag_files(Path(path))
    for f in files:
        if not f.is_file():
            raise BagReadError(f'{f}: listed in metadata.yaml but missing')
    complete = metadata is not None or (len(files) == 1 and Path(path).is_file())
    complete = complete and all(mcap_complete(f) for f in files)
    messages: List[RawMessage] = []
    msgdefs: Dict[str, str] = {}
    topic_types: Dict[str, str] = {}
    reasons = []
    records: List[Dict[str, Any]] = []
    for f in files:
        reason = _read_stream(f, messages, msgdefs, topic_types, records)
        if reason:
            reasons.append(f'{f.name}: {reason}')
    if not messages and not topic_types and (reasons or not complete):
        why = '; '.join(reasons)
        raise BagReadError(f'{path}: not a readable MCAP bag ({why})')
    if complete and not reasons:     # every chunk's CRC held: nothing is missing
        messages.sort(key=lambda m: m.log_time)
        return _RawBag(messages, msgdefs, topic_types, False, '', metadata, records)
    if metadata is None and not reasons:
        reasons.append('no metadata.yaml (the recorder did not close the bag)')
    messages.sort(key=lambda m: m.log_time)
    return _RawBag(messages, msgdefs, topic_types, True, '; '.join(reasons), metadata,
                   records)


#: MCAP opcodes: a record of another kind (the summary section) carries no data of its own.
_OP_FOOTER, _OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK = 0x02, 0x03, 0x04, 0x05, 0x06
_OP_METADATA = 0x0C
_OPCODES = frozenset(range(0x01, 0x10))


def _next_chunk(data: bytes, start: int) -> Optional[int]:
    """Offset of the next byte sequence from ``start`` that frames a chunk record followed by
    a plausible record (how reading goes on after a record whose framing is corrupt)."""
    pos = start
    while True:
        pos = data.find(bytes([_OP_CHUNK]), pos)
        if pos < 0 or pos + 9 > len(data):
            return None
        end = pos + 9 + int.from_bytes(data[pos + 1:pos + 9], 'little')
        if end == len(data) or (end < len(data) and data[end] in _OPCODES):
            return pos
        pos += 1


#: Largest uncompressed chunk [bytes] a bag may declare: the recorder's chunk_size at most
#: (1 GiB) is far more than any chunk it writes (1 MiB by default); and a chunk may expand at
#: most this many times its compressed size (zstd reaches about 20 on these messages).
MAX_CHUNK_BYTES = 1 << 30
MAX_CHUNK_RATIO = 1000


def _chunk_too_large(data: bytes, pos: int, end: int) -> bool:
    """Whether the chunk record at ``pos`` .. ``end`` declares more uncompressed bytes than
    :data:`MAX_CHUNK_BYTES` or :data:`MAX_CHUNK_RATIO` times its own size (56 kB that
    decompress to 1.5 GB of zeros): refused before any decompression."""
    body = pos + 9
    if end - body < 24:
        return False                          # too short to say: its CRC check decides
    declared = int.from_bytes(data[body + 16:body + 24], 'little')
    return declared > MAX_CHUNK_BYTES or declared > MAX_CHUNK_RATIO * max(end - body, 1)


def _records_of(record: bytes) -> Optional[List[Any]]:
    """The records of one top-level MCAP record (a chunk holds many), CRC checked; None when it
    is corrupt (that record only is lost)."""
    records: List[Any] = []
    try:
        for item in StreamReader(io.BytesIO(record), skip_magic=True,
                                 validate_crcs=True).records:
            records.append(item)
    except EndOfFile:
        pass                          # the end of this one record
    except Exception:  # noqa: BLE001 - CRC, compression, framing: that record only
        return None
    return records


def _resolve(schemas: Dict[int, Schema], channels: Dict[int, Channel], found: List[Message],
             messages: List[RawMessage], msgdefs: Dict[str, str],
             topic_types: Dict[str, str]) -> int:
    """Messages of ``found`` with their topic and type into ``messages``; the number whose
    channel's definition was lost. Channels and schemas come from anywhere in the file (the
    summary repeats them): a lost chunk that held a channel's first record does not lose that
    channel's later messages."""
    for schema in schemas.values():
        msgdefs.setdefault(schema.name, schema.data.decode(errors='replace'))
    for channel in channels.values():
        if channel.schema_id in schemas:
            topic_types.setdefault(channel.topic, schemas[channel.schema_id].name)
    unknown = 0
    for record in found:
        known = channels.get(record.channel_id)
        if known is None or known.schema_id not in schemas:
            unknown += 1
            continue
        messages.append(RawMessage(known.topic, schemas[known.schema_id].name,
                                   record.log_time, bytes(record.data)))
    return unknown


def _read_stream(path: Path, messages: List[RawMessage], msgdefs: Dict[str, str],
                 topic_types: Dict[str, str], records_out: Optional[List[Dict[str, Any]]] = None
                 ) -> str:
    """Read one MCAP file record by record, each chunk on its own with its CRC checked: a
    corrupt chunk loses only its own messages (reading goes on with the next chunk, found by
    its framing when the corrupt one's length is wrong too), a file cut short keeps everything
    before the cut. Returns what was lost ('' when nothing was)."""
    schemas: Dict[int, Schema] = {}
    channels: Dict[int, Channel] = {}
    try:
        data = path.read_bytes()
    except OSError as exc:
        return f'unreadable ({exc.strerror})'
    if not data.startswith(MCAP_MAGIC):
        return 'not an MCAP file'
    lost = oversized = 0
    notes: List[str] = []
    found: List[Message] = []
    pos = len(MCAP_MAGIC)
    while pos + 9 <= len(data):
        op = data[pos]
        end = pos + 9 + int.from_bytes(data[pos + 1:pos + 9], 'little')
        if op not in _OPCODES or end > len(data):
            resume = _next_chunk(data, pos + 1)
            if resume is None:
                notes.append(f'cut short after byte {pos}')
                break
            lost += 1
            pos = resume
            continue
        if op == _OP_FOOTER and data[end:] == MCAP_MAGIC:
            break                             # the footer, and the file's closing magic
        if op == _OP_FOOTER:      # a footer with more after it: a record's opcode flipped
            resume = _next_chunk(data, pos + 1)
            lost += 1
            if resume is None:
                notes.append(f'a footer at byte {pos}, not at the end')
                break
            pos = resume
            continue
        if op == _OP_CHUNK and _chunk_too_large(data, pos, end):
            oversized += 1                    # refused before it is decompressed
            pos = end
            continue
        if op in (_OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK, _OP_METADATA):
            records = _records_of(data[pos:end])
            if records is None:               # a corrupt chunk (CRC, compression, framing)
                lost += 1
            _sort_records(records or [], schemas, channels, found, records_out)
        pos = end
    unknown = _resolve(schemas, channels, found, messages, msgdefs, topic_types)
    if unknown:
        notes.append(f'{unknown} messages of a channel whose definition was lost')
    if lost:
        notes.insert(0, f'{lost} corrupt chunk(s) or record(s) skipped')
    if oversized:
        notes.insert(0, f'{oversized} chunk(s) declaring more than {MAX_CHUNK_RATIO} times '
                     f'their size (or {MAX_CHUNK_BYTES >> 20} MiB) uncompressed refused')
    if not notes and not mcap_complete(path):
        notes.append('no footer')
    return '; '.join(notes)


def _sort_records(records: List[Any], schemas: Dict[int, Schema], channels: Dict[int, Channel],
                  found: List[Message], records_out: Optional[List[Dict[str, Any]]]) -> None:
    """The records of one top-level record into the schemas, channels, messages and (the
    rosbag2 metadata record) ``records_out``."""
    for record in records:
        if isinstance(record, Schema):
            schemas[record.id] = record
        elif isinstance(record, Channel):
            channels[record.id] = record
        elif isinstance(record, Message):
            found.append(record)
        elif (isinstance(record, Metadata) and record.name == 'rosbag2'
              and records_out is not None):
            info = _yaml_mapping(record.metadata.get('serialized_metadata', ''))
            if info is not None:
                records_out.append(info)


def _yaml_mapping(text: str) -> Optional[Dict[str, Any]]:
    try:
        value = strict_yaml.load(text)
    except strict_yaml.YamlRefused:
        return None
    return value if isinstance(value, dict) else None


def custom_data_of(raw: '_RawBag') -> Dict[str, str]:
    """The writer's custom data: metadata.yaml's, else the first file's rosbag2 record's."""
    for source in [raw.metadata] + list(raw.records):
        data = source.get('custom_data') if isinstance(source, dict) else None
        if isinstance(data, dict):
            return {str(k): str(v) for k, v in data.items()}
    return {}


# --- decoding ----------------------------------------------------------------------------------
def _decoder(msgdefs: Dict[str, str]) -> Tuple[Typestore, Dict[str, str]]:
    """The Jazzy typestore, extended with the bag's own definitions of any other type."""
    store = typestore()
    failed: Dict[str, str] = {}
    for msgtype, text in msgdefs.items():
        if msgtype in store.types:
            continue
        if not text.strip():
            failed[msgtype] = 'no definition in the bag'
            continue
        try:
            parts = _SEPARATOR.split(text)
            types = dict(get_types_from_msg(parts[0], msgtype))
            for part in parts[1:]:
                head, _, body = part.strip().partition('\n')
                if head.startswith('MSG: '):
                    name = head[5:].strip()
                    if '/msg/' not in name:
                        name = name.replace('/', '/msg/', 1)
                    types.update(get_types_from_msg(body, name))
            store.register(types)
        except Exception as exc:  # a definition rosbags cannot parse: skip that type
            failed[msgtype] = f'cannot parse its definition ({" ".join(str(exc).split())})'
    return store, failed


def iter_decoded(path: Path) -> Iterator[Tuple[RawMessage, Any]]:
    """(raw message, deserialised message) for every decodable message."""
    raw = read_raw(path)
    store, failed = _decoder(raw.msgdefs)
    for m in raw.messages:
        if m.msgtype in failed or m.msgtype not in store.types:
            continue
        try:
            msg = deserialize(store, m.data, m.msgtype)
        except Exception:  # noqa: BLE001 - one corrupt message: the rest are read
            continue
        yield m, msg


def deserialize(store: Typestore, data: bytes, msgtype: str) -> Any:
    """The message in CDR ``data``. A serializer may pad the end to a multiple of 8 bytes
    (rclpy's ``serialize_message`` does, with uninitialised bytes), which the strict size check
    refuses: then the same bytes without 1 to 7 trailing ones are tried before giving up."""
    try:
        return store.deserialize_cdr(data, msgtype)
    except Exception as first:  # noqa: BLE001 - re-raised below when no trim helps
        if 'size mismatch' not in str(first):
            raise
        for trim in range(1, min(8, len(data) - 4)):
            try:
                return store.deserialize_cdr(data[:-trim], msgtype)
            except Exception:  # noqa: BLE001 - try the next length
                continue
        raise first


def _seconds(stamp: Any) -> float:
    return stamp_seconds(stamp.sec, stamp.nanosec)


def _yaw(q: Any) -> float:
    return yaw_of(q.x, q.y, q.z, q.w)


#: The fields of :class:`RobotTrack` that each kind of message fills, in the order of its rows.
ODOM_FIELDS = ('t', 'x', 'y', 'theta', 'v', 'omega')
CMD_FIELDS = ('cmd_t', 'v_cmd', 'omega_cmd')
WHEEL_FIELDS = ('wheel_t', 'wheel_right', 'wheel_left', 'wheel_right_cmd', 'wheel_left_cmd')


#: The message types each kind of topic may hold (another type there is ignored and counted).
EXPECTED_TYPES = {
    'odom': ('nav_msgs/msg/Odometry',),
    'cmd_vel': ('geometry_msgs/msg/TwistStamped', 'geometry_msgs/msg/Twist'),
    'joint_states': ('sensor_msgs/msg/JointState',),
    'wheel_commands': ('sensor_msgs/msg/JointState',),
    REFERENCE_PATH: ('nav_msgs/msg/Path',),
    '/diagnostics': ('diagnostic_msgs/msg/DiagnosticArray',),
}
#: A track's stamps farther from its median stamp than this [s], or than twice the span of its
#: middle 80 % if that is more, are refused as not of this run (a run's own stamps are all
#: within 0.625 of that span of the median; a few foreign ones move neither).
STAMP_MARGIN = 60.0
#: A recorded pose farther than this [m] from the median of its five nearest samples in time
#: is refused: no robot of the formation goes there and back between two samples.
SPIKE_DISTANCE = 10.0
#: ... and so is one farther from that median than this speed [m/s] covers over the five
#: samples' time span (at least SPIKE_FLOOR [m]): a jump of 9 m in 0.04 s is no robot's.
SPIKE_SPEED = 50.0
SPIKE_FLOOR = 0.5


def _header_problem(header: Any) -> Optional[str]:
    """Why a recorded header stamp is not a time (the nodes' stamp check, and its fields)."""
    stamp = header.stamp
    if not 0 <= stamp.nanosec < 1_000_000_000:
        return 'nanosec out of range'
    return stamp_problem(int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec))


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


@dataclass(frozen=True)
class TfPlacement:
    """Robots placed through the recorded TF tree, as ``pose_source:=tf`` places them live:
    each follower's pose is that of its ``base_frame`` (a pattern, see
    :func:`formation_control.core.inputs.tf_buffer.robot_frame`) in ``world_frame`` at its
    odometry's stamp, each edge within ``transform_timeout`` [s] of it."""

    world_frame: str = 'world'
    base_frame: str = '{robot}/base_link'
    transform_timeout: float = 0.5


class _Placer:
    """The recorded /tf and /tf_static in log order, and odometry placed through them."""

    def __init__(self, placement: TfPlacement) -> None:
        self.placement = placement
        self.buffer = TransformBuffer()
        self.timeout_ns = int(round(placement.transform_timeout * NS_PER_S))

    def take(self, msg: Any, static: bool) -> List[str]:
        """A recorded TFMessage into the tree; why each transform it refused was (the live
        nodes refuse the same)."""
        return self.buffer.add_message(msg.transforms, static)[1]

    def place(self, robot: str, msg: Any, x: float, y: float, yaw: float) -> Tuple[
            float, float, float]:
        """The robot's pose in the world frame (raises TransformUnavailable)."""
        stamp = to_ns(int(msg.header.stamp.sec), int(msg.header.stamp.nanosec))
        self.buffer.add_odometry(msg.header.frame_id, msg.child_frame_id, stamp, x, y, yaw)
        frame = robot_frame(self.placement.base_frame, robot)
        return self.buffer.lookup(self.placement.world_frame, frame, stamp,
                                  self.timeout_ns).pose()


class _Tracks:
    """What :func:`read_bag` collects, message by message: rows per robot, the diagnostics and
    the reference path. Every message goes through the nodes' input checks first
    (:mod:`formation_control.core.inputs.received`); :meth:`add` says why one is refused."""

    def __init__(self, placement: Optional[TfPlacement] = None) -> None:
        self.placer = _Placer(placement) if placement is not None else None
        self.odom: Dict[str, List[Tuple[float, ...]]] = {}
        self.cmd: Dict[str, List[Tuple[float, ...]]] = {}
        self.wheel_rows: Dict[str, Dict[float, List[float]]] = {}   # stamp -> r, l, r cmd, l cmd
        self.diagnostics: List[DiagnosticSample] = []
        self.reference_start: Optional[float] = None
        self.reference_path = np.empty((0, 2))
        self.reference_plans: List[np.ndarray] = []
        self.refused: Dict[str, Dict[str, int]] = {}
        self.repeated: Dict[str, int] = {}
        self.conflicts: Dict[str, int] = {}
        #: the run's span [s] as the bulk of the states establishes it (None: too few)
        self.span: Optional[Tuple[float, float]] = None

    def add(self, m: RawMessage, msg: Any, robot: str, kind: str) -> Optional[str]:
        """One decoded message of ``robot``'s topic ``kind`` (or a formation-wide topic); why
        it is refused (None: taken)."""
        if hasattr(msg, 'header'):
            problem = _header_problem(msg.header)
            if problem is not None:
                return problem
        if m.topic == REFERENCE_PATH:
            return self._reference(msg)
        if m.topic == '/diagnostics':
            t = _seconds(msg.header.stamp)
            for s in msg.status:
                self.diagnostics.append(DiagnosticSample(
                    t, s.name, int(s.level), s.message, {kv.key: kv.value for kv in s.values}))
            return None
        if kind == 'odom':
            return self._odometry(robot, msg)
        if kind == 'cmd_vel':
            twist = msg.twist if hasattr(msg, 'twist') else msg
            if not _finite(twist.linear.x, twist.angular.z):
                # the robot refuses it; its controller broke w_max: a violation, as the
                # checker counts it
                self.refuse(m.topic, 'command not finite (a w_max violation)')
            t = _seconds(msg.header.stamp) if hasattr(msg, 'header') else m.log_time * 1e-9
            self.cmd.setdefault(robot, []).append((t, twist.linear.x, twist.angular.z))
            return None
        return self._wheels(robot, kind, msg)

    def _odometry(self, robot: str, msg: Any) -> Optional[str]:
        p, tw = msg.pose.pose, msg.twist.twist
        q = p.orientation
        problem = pose_problem(p.position.x, p.position.y, q.x, q.y, q.z, q.w)
        if problem is None and not _finite(tw.linear.x, tw.angular.z):
            problem = 'twist not finite'
        if problem is not None:
            return problem
        x, y, yaw = p.position.x, p.position.y, _yaw(q)
        if self.placer is not None and robot != LEADER:
            try:
                x, y, yaw = self.placer.place(robot, msg, x, y, yaw)
            except TransformUnavailable:
                return (f'no transform into {self.placer.placement.world_frame} at its stamp '
                        '(pose_source tf)')
        self.odom.setdefault(robot, []).append((
            _seconds(msg.header.stamp), x, y, yaw, tw.linear.x, tw.angular.z))
        return None

    def _reference(self, msg: Any) -> Optional[str]:
        path = np.array([(p.pose.position.x, p.pose.position.y) for p in msg.poses],
                        dtype=float).reshape(-1, 2)
        if not np.all(np.isfinite(path)):
            return 'reference path not finite'
        self.reference_start = _seconds(msg.header.stamp)
        self.reference_path = path
        stamps = np.array([_seconds(p.header.stamp) for p in msg.poses], dtype=float)
        if stamps.size and np.all(stamps > 0) and np.all(np.diff(stamps) >= 0):
            self.reference_plans.append(np.column_stack((stamps, path)))
        elif stamps.size > 1 and stamps[0] == 0.0 and np.all(np.diff(stamps[1:]) > 0):
            self.reference_plans.append(np.column_stack((stamps, path)))     # from t = 0
        return None

    def _wheels(self, robot: str, kind: str, msg: Any) -> Optional[str]:
        if not _finite(*msg.velocity):
            return 'wheel speed not finite'
        t = _seconds(msg.header.stamp)
        speeds = dict(zip(msg.name, msg.velocity))
        row = self.wheel_rows.setdefault(robot, {}).setdefault(t, [math.nan] * 4)
        if 'wheel_right_joint' in speeds:       # names as a URDF has them
            first = 0 if kind == 'joint_states' else 2
            row[first] = speeds['wheel_right_joint']
            row[first + 1] = speeds.get('wheel_left_joint', math.nan)
        elif kind == 'joint_states':            # older bags: applied r, l, commanded r, l
            vel = list(msg.velocity) + [math.nan] * 4
            row[:] = vel[:4]
        return None

    def refuse(self, topic: str, reason: str, count: int = 1) -> None:
        """Count ``count`` messages of ``topic`` not used, for ``reason``."""
        reasons = self.refused.setdefault(topic, {})
        reasons[reason] = reasons.get(reason, 0) + count

    def _spikes(self, topic: str, columns: List[np.ndarray]) -> List[np.ndarray]:
        """Odometry columns without the poses farther than :data:`SPIKE_DISTANCE` from the
        median of their five nearest samples in time (a foreign pose among the robot's own:
        the robot cannot have gone there and come back)."""
        t, x, y = columns[0], columns[1], columns[2]
        if x.size < 5:
            return columns
        pad = np.pad(np.stack([x, y]), ((0, 0), (2, 2)), mode='edge')
        windows = np.lib.stride_tricks.sliding_window_view(pad, 5, axis=1)
        middle = np.median(windows, axis=2)
        times = np.lib.stride_tricks.sliding_window_view(np.pad(t, 2, mode='edge'), 5)
        reach = np.clip(SPIKE_SPEED * (times[:, -1] - times[:, 0]), SPIKE_FLOOR, SPIKE_DISTANCE)
        far = np.hypot(x - middle[0], y - middle[1]) > reach
        if far.any():
            self.refuse(topic, 'pose far from its neighbours in time', int(far.sum()))
            columns = [c[~far] for c in columns]
        return columns

    def _track(self, topic: str, rows: List[Tuple[float, ...]], width: int) -> List[np.ndarray]:
        """The rows of one topic as columns in stamp order: stamps far from the rest refused,
        the first message of a repeated stamp kept (the others counted in ``repeated``)."""
        columns = _columns(rows, width)
        t = columns[0]
        if t.size >= 5:
            low, middle, high = np.percentile(t, [10.0, 50.0, 90.0])
            reach = max(STAMP_MARGIN, 2.0 * float(high - low))
            inside = np.abs(t - middle) <= reach
            if not inside.all():
                self.refuse(topic, 'stamp far outside the run', int((~inside).sum()))
                columns = [c[inside] for c in columns]
        if topic.endswith('/odom'):
            columns = self._spikes(topic, columns)
        kept = _dedupe(columns)
        if kept[0].size < columns[0].size:
            self.repeated[topic] = columns[0].size - kept[0].size
            conflicts = _conflicts(columns)
            if conflicts:
                self.conflicts[topic] = conflicts
        return kept

    def robots(self) -> Dict[str, RobotTrack]:
        """A :class:`RobotTrack` per robot, each array in stamp order (see :meth:`_track`)."""
        wheels = {robot: [(t, *row) for t, row in rows.items()]
                  for robot, rows in self.wheel_rows.items()}
        out = {}
        for name in sorted(set(self.odom) | set(self.cmd) | set(wheels)):
            columns: Dict[str, np.ndarray] = {}
            for fields_, rows, kind in ((ODOM_FIELDS, self.odom, 'odom'),
                                        (CMD_FIELDS, self.cmd, 'cmd_vel'),
                                        (WHEEL_FIELDS, wheels, 'joint_states')):
                topic = f'/formation/leader/{kind}' if name == LEADER else f'/{name}/{kind}'
                columns.update(zip(fields_, self._track(topic, rows.get(name, []),
                                                        len(fields_))))
            out[name] = RobotTrack(name=name, **columns)
        return self._within_run(out)

    def _within_run(self, tracks: Dict[str, RobotTrack]) -> Dict[str, RobotTrack]:
        """Every robot's samples within the run's span as the majority of the recorded state
        streams establishes it: each odometry and command stream spans its 1st to 99th
        percentile stamp; of the spans that hold the most streams' median stamps (the
        tightest on a tie), the median start and end of the streams it holds, widened by
        STAMP_MARGIN or a tenth of the span, are the run's. A stream or a message
        stamped outside it (four leader states, the last 2e5 s on; a whole follower 2e9 s
        away) is refused and counted, not analysed nor simulated."""
        streams = [a for track in tracks.values() for a in (track.t, track.cmd_t) if a.size]
        if sum(a.size for a in streams) < 10:
            return tracks
        spans = [(float(np.percentile(a, 1.0)), float(np.percentile(a, 99.0)), a.size)
                 for a in streams]
        centres = [float(np.median(a)) for a in streams]

        def support(span: Tuple[float, float, int]) -> Tuple[int, float]:
            reach = max(STAMP_MARGIN, 0.1 * (span[1] - span[0]))
            inside = sum(span[0] - reach <= c <= span[1] + reach for c in centres)
            return inside, span[0] - span[1]          # on a tie, the tightest
        best = max(spans, key=support)
        reach = max(STAMP_MARGIN, 0.1 * (best[1] - best[0]))
        agreed = [s for s, c in zip(spans, centres) if best[0] - reach <= c <= best[1] + reach]
        low = float(np.median([s[0] for s in agreed]))
        high = float(np.median([s[1] for s in agreed]))
        reach = max(STAMP_MARGIN, 0.1 * (high - low))
        low, high = low - reach, high + reach
        self.span = (low, high)
        out = {}
        for name, track in tracks.items():
            fields_ = dict(track.__dict__)
            for time_key, keys, kind in (('t', ODOM_FIELDS, 'odom'),
                                         ('cmd_t', CMD_FIELDS, 'cmd_vel'),
                                         ('wheel_t', WHEEL_FIELDS, 'joint_states')):
                t = fields_[time_key]
                inside = (t >= low) & (t <= high)
                if not inside.all():
                    topic = (f'/formation/leader/{kind}' if name == LEADER
                             else f'/{name}/{kind}')
                    self.refuse(topic, "stamp outside the run's span (the other streams')",
                                int((~inside).sum()))
                    for key in keys:
                        fields_[key] = fields_[key][inside]
            out[name] = RobotTrack(**fields_)
        return out


def _expected(topic: str, kind: str, msgtype: str) -> Optional[str]:
    """Why a message of ``msgtype`` on ``topic`` is not what the topic holds (None: it is)."""
    allowed = EXPECTED_TYPES.get(topic) or EXPECTED_TYPES.get(kind)
    if allowed is None or msgtype in allowed:
        return None
    return f'of type {msgtype}, not {" or ".join(allowed)}'


def _skipped_topics(raw: _RawBag, store: Typestore, failed: Dict[str, str]) -> Dict[str, str]:
    """The topics whose type cannot be decoded, with why."""
    skipped = {topic: f'{msgtype}: {failed[msgtype]}' for topic, msgtype in
               raw.topic_types.items() if msgtype in failed}
    for topic, msgtype in raw.topic_types.items():
        if msgtype not in store.types and topic not in skipped:
            skipped[topic] = f'{msgtype}: unknown message type (no definition in the bag)'
    return skipped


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
        if tracks.placer is not None and m.topic in ('/tf', '/tf_static'):
            _take_transforms(tracks, store, m, failed)
            continue
        named, kind = _robot_topic(m.topic)
        if named is None and m.topic not in ('/diagnostics', REFERENCE_PATH):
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
        tracks.refuse(REFERENCE_PATH, "stamp outside the run's span: not taken as t = 0")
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
                                              m.topic == '/tf_static'):
                tracks.refuse(m.topic, f'transform refused: {problem}')
        except Exception:  # noqa: BLE001 - one corrupt message: counted, the rest read
            why = 'undecodable'
    if why is not None:
        tracks.refuse(m.topic, why)


def _undecodable(msgtype: str, store: Typestore, failed: Dict[str, str]) -> Optional[str]:
    if msgtype in failed:
        return f'undecodable ({failed[msgtype]})'
    if msgtype not in store.types:
        return f'undecodable ({msgtype}: no definition in the bag)'
    return None


def _robot_topic(topic: str) -> Tuple[Optional[str], str]:
    if topic in _LEADER_TOPICS:
        return LEADER, _LEADER_TOPICS[topic]
    match = _ROBOT_TOPIC.match(topic)
    if match and match.group('robot') != 'formation':
        return match.group('robot'), match.group('kind')
    return None, ''


def _columns(rows: List[Tuple[float, ...]], width: int) -> List[np.ndarray]:
    if not rows:
        return [np.empty(0) for _ in range(width)]
    array = np.asarray(sorted(rows, key=lambda r: r[0]), dtype=float)
    return [array[:, i].copy() for i in range(width)]


def _conflicts(cols: List[np.ndarray]) -> int:
    """How many stamps of ``cols`` (stamp order, arrival order within a stamp) have a message
    that differs from the first of that stamp (a resend is the same message again)."""
    t = cols[0]
    keep = np.concatenate([[True], np.diff(t) > 0])
    first = np.flatnonzero(keep)[np.cumsum(keep) - 1]
    differs = np.zeros(t.size, dtype=bool)
    for column in cols[1:]:
        a, b = column, column[first]
        differs |= ~((a == b) | (np.isnan(a) & np.isnan(b)))
    return int(np.unique(first[differs]).size)


def _dedupe(cols: List[np.ndarray]) -> List[np.ndarray]:
    """Drop repeated samples of the same stamp (lockstep resends on a repeated tick)."""
    t = cols[0]
    if t.size < 2:
        return cols
    keep = np.concatenate([[True], np.diff(t) > 0])
    return [c[keep] for c in cols]
