"""The MCAP container of a recorded run, record by record: the files of a bag directory (its
metadata.yaml) or a lone ``.mcap``, each chunk read on its own with its CRC checked and its
declared size bounded (a corrupt chunk loses only its own messages, a file cut short keeps
every complete chunk), the messages in log order and the custom data. No decoding.
"""
from __future__ import annotations

import io
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, List, Optional, Tuple

from mcap.exceptions import EndOfFile
from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

from formation_control.core.config import strict_yaml


MCAP_MAGIC = b'\x89MCAP0\r\n'


#: Largest metadata.yaml read [bytes] (a recorder's is a few kB).
MAX_METADATA_BYTES = 16 << 20


_SEPARATOR = re.compile(r'^=+\s*$', re.MULTILINE)


class BagReadError(Exception):
    """The path is not a readable bag (missing, not MCAP, corrupt beyond its first record)."""


@dataclass(frozen=True)
class RawMessage:
    """One recorded message, still CDR-serialised."""

    topic: str
    msgtype: str
    log_time: int          # ns
    data: bytes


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
            try:
                outside = inside not in f.resolve().parents
            except (OSError, RuntimeError, ValueError) as exc:     # a symlink loop, a NUL
                why = ' '.join(str(exc).split())[:120]
                raise BagReadError(f'{meta_path}: lists {f.name[:80]!r}, which is no file '
                                   f'name ({why})') from None
            if outside:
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
