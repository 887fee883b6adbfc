"""A rosbag2 (format 9) MCAP bag writer: what ``ros2 bag record -s mcap`` produces.

The container is written by the ``mcap`` library (chunked, zstd or lz4, CRCs); this module adds
the rosbag2 conventions: ``<name>_<i>.mcap`` files in a bag directory, ros2msg schemas, CDR
channels with their offered QoS profiles, a ``rosbag2`` metadata record, and ``metadata.yaml``
with per-topic counts, start and duration. Split by size or by duration is optional. A file cut
short by a crash keeps every chunk written before it (the writer flushes after each chunk).
"""
from __future__ import annotations

import struct
from itertools import chain
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any, Dict, Iterable, List, Optional, Tuple

import yaml
from mcap.opcode import Opcode
from mcap.records import MessageIndex
from mcap.writer import CompressionType, Writer as McapWriter

from formation_control.bag.schemas import definition
from formation_control.core.config.parser import ros_params_document

#: custom_data keys: the scenario parameters of the run (a params file), the run's description
SCENARIO_KEY = 'formation_control.scenario'
RUN_KEY = 'formation_control.run'

COMPRESSIONS = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
                'none': CompressionType.NONE}


def run_custom_data(scenario: Dict[str, Any], run_info: str, log_time: str) -> Dict[str, str]:
    """What the recorder stores with the bag: the scenario parameters it was started with (a
    params file ``analyze`` reads back as the run's config), the run's description, the log
    time."""
    data = {'formation_control.log_time': log_time}
    if scenario:
        data[SCENARIO_KEY] = yaml.safe_dump(ros_params_document(scenario), sort_keys=False)
    if run_info:
        data[RUN_KEY] = run_info
    return data


#: A Message record's opcode, length and fixed fields (MCAP spec): opcode u8, record length
#: u64, channel id u16, sequence u32, log time u64, publish time u64, then the data.
_MESSAGE_HEAD = struct.Struct('<BQHIQQ')
_MESSAGE_FIELDS = 2 + 4 + 8 + 8
#: messages taken before they go into the open chunk in one run (about two lockstep steps of
#: Example 2): the per-message cost of the mcap writer's bookkeeping is paid once a run
PENDING_RUN = 64


class _PackedIndex(MessageIndex):
    """A chunk's message index of one channel, written in one struct call where
    ``MessageIndex.write`` makes two calls a message (a third of the writer's time): the same
    record, byte for byte."""

    def write(self, stream: Any) -> None:
        stream.start_record(Opcode.MESSAGE_INDEX)
        stream.write2(self.channel_id)
        stream.write4(len(self.records) * 16)
        stream.write(struct.pack(f'<{2 * len(self.records)}Q', *chain.from_iterable(self.records)))
        stream.finish_record()


def add_message_fast(writer: McapWriter, channel_id: int, log_time: int, data: bytes,
                     publish_time: int, sequence: int) -> bool:
    """What ``writer.add_message`` does for a chunked file: ``add_messages_fast`` of one
    message. Returns whether it closed a chunk."""
    return add_messages_fast(writer, ((channel_id, log_time, data, publish_time, sequence),))


def add_messages_fast(writer: McapWriter,
                      messages: Iterable[Tuple[int, int, bytes, int, int]]) -> bool:
    """What ``writer.add_message`` does for each of ``messages`` (channel id, log time [ns],
    data, publish time [ns], sequence), in order, for a chunked file (statistics, the chunk's
    index and times, the record, a chunk closed past the chunk size), packing each record with
    one struct call and a run into the chunk with one write, where ``add_message`` builds a
    Message object and writes it field by field (48 us a message in a 50-robot run). The same
    bytes: ``test_bag_writer.py`` compares the files. Another mcap version or a writer
    without chunks: ``add_message``. Returns whether a chunk was closed (the chunk count
    moved: no system call), True when the writer keeps no count (the caller then flushes)."""
    stats = getattr(writer, '_Writer__statistics', None)
    chunk = getattr(writer, '_Writer__chunk_builder', None)
    limit = getattr(writer, '_Writer__chunk_size', None)
    closed = getattr(stats, 'chunk_count', None)
    if (stats is None or chunk is None or not isinstance(limit, int)
            or getattr(getattr(chunk, 'record_writer', None), '_buffer', None) is None):
        return _add_messages(writer, messages)
    counts = stats.channel_message_counts
    pack = _MESSAGE_HEAD.pack
    head = _MESSAGE_HEAD.size
    # the file's and the chunk's message time ranges and counts, kept in locals over the run
    # and stored back before a chunk closes and at the end
    file_empty, file_start, file_end = (stats.message_count == 0, stats.message_start_time,
                                        stats.message_end_time)
    chunk_empty, chunk_start, chunk_end = (chunk.num_messages == 0, chunk.message_start_time,
                                           chunk.message_end_time)
    in_file = in_chunk = 0
    indices = chunk.message_indices
    position = chunk.record_writer._buffer.tell()
    parts: List[bytes] = []
    for channel_id, log_time, data, publish_time, sequence in messages:
        if file_empty or log_time < file_start:
            file_start, file_empty = log_time, False
        if log_time > file_end:
            file_end = log_time
        if chunk_empty or log_time < chunk_start:
            chunk_start, chunk_empty = log_time, False
        if log_time > chunk_end:
            chunk_end = log_time
        counts[channel_id] += 1
        in_file += 1
        in_chunk += 1
        index = indices.get(channel_id)
        if not index:
            index = indices[channel_id] = _PackedIndex(channel_id=channel_id, records=[])
        index.records.append((log_time, position))
        parts.append(pack(Opcode.MESSAGE, _MESSAGE_FIELDS + len(data), channel_id, sequence,
                          log_time, publish_time))
        parts.append(data)
        position += head + len(data)
        if position > limit:            # what add_message's __maybe_finalize_chunk decides
            chunk.record_writer._buffer.write(b''.join(parts))
            parts.clear()
            chunk.num_messages += in_chunk
            chunk.message_start_time, chunk.message_end_time = chunk_start, chunk_end
            writer._Writer__maybe_finalize_chunk()  # type: ignore[attr-defined]
            chunk = writer._Writer__chunk_builder  # type: ignore[attr-defined]
            chunk_empty, chunk_start, chunk_end = (chunk.num_messages == 0,
                                                   chunk.message_start_time,
                                                   chunk.message_end_time)
            in_chunk = 0
            indices = chunk.message_indices
            position = chunk.record_writer._buffer.tell()
    if parts:
        chunk.record_writer._buffer.write(b''.join(parts))
    chunk.num_messages += in_chunk
    chunk.message_start_time, chunk.message_end_time = chunk_start, chunk_end
    stats.message_count += in_file
    stats.message_start_time, stats.message_end_time = file_start, file_end
    return bool(stats.chunk_count != closed)


def _add_messages(writer: McapWriter,
                  messages: Iterable[Tuple[int, int, bytes, int, int]]) -> bool:
    """``add_messages_fast`` by mcap's own ``add_message``."""
    stats = getattr(writer, '_Writer__statistics', None)
    closed = getattr(stats, 'chunk_count', None)
    for channel_id, log_time, data, publish_time, sequence in messages:
        writer.add_message(channel_id=channel_id, log_time=log_time, data=data,
                           publish_time=publish_time, sequence=sequence)
    return not isinstance(closed, int) or getattr(stats, 'chunk_count', None) != closed


class BagError(Exception):
    """The bag cannot be written (exists already, bad option)."""


@dataclass
class _Topic:
    name: str
    msgtype: str
    qos: List[Dict[str, Any]]
    msgdef: str
    rihs01: str
    count: int = 0
    channel_ids: Dict[int, int] = field(default_factory=dict)   # file index -> channel id


@dataclass
class _File:
    path: Path
    stream: IO[bytes]
    writer: McapWriter
    start: int = 2 ** 63 - 1
    end: int = 0
    count: int = 0
    schema_ids: Dict[str, int] = field(default_factory=dict)


def qos_dict(history: str = 'keep_last', depth: int = 10, reliability: str = 'reliable',
             durability: str = 'volatile') -> Dict[str, Any]:
    """An offered QoS profile in the rosbag2 v9 metadata form."""
    infinite = {'sec': 9223372036, 'nsec': 854775807}
    return {'history': history, 'depth': depth, 'reliability': reliability,
            'durability': durability, 'deadline': dict(infinite), 'lifespan': dict(infinite),
            'liveliness': 'automatic', 'liveliness_lease_duration': dict(infinite),
            'avoid_ros_namespace_conventions': False}


class BagWriter:
    """Write a rosbag2 MCAP bag directory.

    Parameters
    ----------
    path : Path
        Bag directory; must not exist.
    compression : str
        'zstd', 'lz4' or 'none' (chunk compression).
    chunk_size : int
        Uncompressed chunk size [bytes] before a chunk is closed and flushed.
    max_bag_size : int
        Split to a new file beyond this many bytes (0: never).
    max_bag_duration : float
        Split to a new file after this many seconds of messages (0: never).
    custom_data : dict
        Strings stored under ``custom_data`` in the bag's metadata (metadata.yaml and the
        ``rosbag2`` record of every file), as rosbag2 stores a writer's custom data.
    """

    def __init__(self, path: Path, compression: str = 'zstd', chunk_size: int = 1 << 20,
                 max_bag_size: int = 0, max_bag_duration: float = 0.0,
                 custom_data: Optional[Dict[str, str]] = None) -> None:
        self.path = Path(path)
        self.custom_data = {'writer': 'formation_control recorder',
                            **{str(k): str(v) for k, v in (custom_data or {}).items()}}
        if self.path.exists():
            raise BagError(f'{self.path} exists already, not overwriting')
        if compression not in COMPRESSIONS:
            raise BagError(f'compression {compression!r}: must be one of '
                           f'{", ".join(COMPRESSIONS)}')
        if chunk_size < 64:
            raise BagError(f'chunk_size {chunk_size}: must be >= 64 bytes')
        self.compression = compression
        self.chunk_size = int(chunk_size)
        self.max_bag_size = int(max_bag_size)
        self.max_bag_duration_ns = int(max_bag_duration * 1e9)
        self.path.mkdir(parents=True)
        self.topics: Dict[str, _Topic] = {}
        self.files: List[_File] = []
        self.closed = False
        #: messages taken and not yet in the file: (topic, log time [ns], data)
        self._pending: List[Tuple[_Topic, int, bytes]] = []
        self._run = 1 if self.max_bag_size or self.max_bag_duration_ns else PENDING_RUN
        self._open_file()

    # --- files ------------------------------------------------------------------------------
    def _open_file(self) -> None:
        index = len(self.files)
        path = self.path / f'{self.path.name}_{index}.mcap'
        stream = path.open('xb')
        writer = McapWriter(stream, chunk_size=self.chunk_size,
                            compression=COMPRESSIONS[self.compression])
        writer.start(profile='ros2', library='formation_control recorder')
        self.files.append(_File(path, stream, writer))
        for topic in self.topics.values():
            self._register(topic)

    def _register(self, topic: _Topic) -> None:
        current = self.files[-1]
        if topic.msgtype not in current.schema_ids:
            current.schema_ids[topic.msgtype] = current.writer.register_schema(
                name=topic.msgtype, encoding='ros2msg', data=topic.msgdef.encode())
        topic.channel_ids[len(self.files) - 1] = current.writer.register_channel(
            topic=topic.name, message_encoding='cdr',
            schema_id=current.schema_ids[topic.msgtype],
            metadata={'offered_qos_profiles': yaml.safe_dump(topic.qos, sort_keys=False),
                      'topic_type_hash': topic.rihs01})

    def _finish_file(self, current: _File) -> None:
        current.writer.add_metadata('rosbag2', {'serialized_metadata': yaml.safe_dump(
            self._metadata()['rosbag2_bagfile_information'], sort_keys=False)})
        current.writer.finish()  # type: ignore[no-untyped-call]  # mcap's Writer is unannotated
        current.stream.close()

    def _maybe_split(self, timestamp: int) -> None:
        current = self.files[-1]
        if not current.count:
            return
        too_big = self.max_bag_size and current.stream.tell() >= self.max_bag_size
        too_long = (self.max_bag_duration_ns
                    and timestamp - current.start >= self.max_bag_duration_ns)
        if too_big or too_long:
            self._finish_file(current)
            self._open_file()

    # --- topics and messages ----------------------------------------------------------------
    def add_topic(self, name: str, msgtype: str,
                  qos: Optional[List[Dict[str, Any]]] = None) -> None:
        """Declare a topic; raises UnknownMessageType when its definition is nowhere."""
        if name in self.topics:
            return
        msgdef, rihs01 = definition(msgtype)
        self._write_pending()           # its channel record after the messages taken before
        topic = _Topic(name, msgtype, qos or [qos_dict()], msgdef, rihs01)
        self.topics[name] = topic
        self._register(topic)

    def write(self, topic_name: str, timestamp: int, data: bytes) -> None:
        """Write one CDR-serialised message with log time ``timestamp`` [ns].

        Messages are taken in runs of PENDING_RUN, one by one when the bag splits: a run
        goes into the open chunk at once, message by message as mcap would add them, so the
        file holds the same bytes, and a crash loses no more than the open chunk it would
        have lost."""
        self._pending.append((self.topics[topic_name], timestamp, data))
        if len(self._pending) >= self._run:
            self._write_pending()

    def _write_pending(self) -> None:
        """The messages taken since the last run, into the current file."""
        pending, self._pending = self._pending, []
        if not pending:
            return
        if self._run == 1:                     # a bag that splits: decided message by message
            self._maybe_split(pending[0][1])
        index = len(self.files) - 1
        current = self.files[index]
        run = []
        start, end = current.start, current.end
        for topic, timestamp, data in pending:
            run.append((topic.channel_ids[index], timestamp, bytes(data), timestamp,
                        topic.count))
            topic.count += 1
            if timestamp < start:
                start = timestamp
            if timestamp > end:
                end = timestamp
        current.count += len(run)
        current.start, current.end = start, end
        if add_messages_fast(current.writer, run):
            current.stream.flush()                   # a chunk was closed: make it durable

    @property
    def message_count(self) -> int:
        """Messages written so far (the run not yet in the file too)."""
        return sum(t.count for t in self.topics.values()) + len(self._pending)

    # --- metadata ---------------------------------------------------------------------------
    def _metadata(self) -> Dict[str, Any]:
        start = min((f.start for f in self.files if f.count), default=0)
        end = max((f.end for f in self.files if f.count), default=0)
        return {'rosbag2_bagfile_information': {
            'version': 9,
            'storage_identifier': 'mcap',
            'duration': {'nanoseconds': max(0, end - start)},
            'starting_time': {'nanoseconds_since_epoch': start},
            'message_count': self.message_count,
            'topics_with_message_count': [
                {'topic_metadata': {'name': t.name, 'type': t.msgtype,
                                    'serialization_format': 'cdr',
                                    'offered_qos_profiles': t.qos,
                                    'type_description_hash': t.rihs01},
                 'message_count': t.count} for t in self.topics.values()],
            'compression_format': '',
            'compression_mode': '',
            'relative_file_paths': [f.path.name for f in self.files],
            'files': [{'path': f.path.name,
                       'starting_time': {'nanoseconds_since_epoch': f.start if f.count else 0},
                       'duration': {'nanoseconds': max(0, f.end - f.start) if f.count else 0},
                       'message_count': f.count} for f in self.files],
            'custom_data': dict(self.custom_data),
            'ros_distro': 'jazzy',
        }}

    def close(self) -> None:
        """Finish the last file (summary, footer) and write metadata.yaml."""
        if self.closed:
            return
        self._write_pending()
        self.closed = True
        self._finish_file(self.files[-1])
        self._write_metadata()

    def _write_metadata(self) -> None:
        """metadata.yaml, whole or not at all (written aside, then renamed)."""
        target = self.path / 'metadata.yaml'
        part = self.path / 'metadata.yaml.part'
        try:
            part.write_text(yaml.safe_dump(self._metadata(), sort_keys=False))
            part.replace(target)
        finally:
            part.unlink(missing_ok=True)

    def abandon(self) -> None:
        """Stop after a write failed (a full disk): close the file as it is, without the
        summary it can no longer take; every chunk flushed before stays readable. Tries to
        write metadata.yaml (small, it may still fit)."""
        if self.closed:
            return
        self.closed = True
        self._pending = []                     # not in the file, and they cannot be now
        stream = self.files[-1].stream
        try:
            stream.close()
        except OSError:
            pass
        try:
            self._write_metadata()
        except OSError:
            pass
