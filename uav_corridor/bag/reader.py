"""Read MCAP bags (ours, rosbag2's, any `ros2` profile file) with the `mcap` library, and
recover what a damaged file still holds.

`BagReader(path)` opens a `.mcap` file or a bag directory (files from `metadata.yaml`, else
all `*.mcap` by their index). `summary()` is `bag info`: it uses the file's summary section
when the file ends properly, and scans the records otherwise. `messages()` yields the raw CDR
messages in file order (= receive order for bags written by a recorder); `read()` and
`read_messages()` also deserialize them with rclpy, without any DDS.

Damage handling (the scan): every record is read sequentially with CRC validation; a chunk
that fails its CRC or cannot be decompressed is skipped and the scan goes on; a file that ends
inside a record (cut mid-chunk, a recorder killed hard) keeps every complete chunk before the
cut; bytes after the end of the MCAP data (garbage appended) are reported. Each problem is a
one-line string in `reader.problems` and in the summary. Channels whose schema is not a ROS 2
message definition or whose type is not installed are skipped with a warning (`warnings`).
"""

from __future__ import annotations

import logging
import os
import struct
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import zstandard
from mcap.exceptions import EndOfFile, McapError
from mcap.opcode import Opcode
from mcap.reader import SeekingReader
from mcap.records import Channel, Chunk, Footer, Header, Message, MessageIndex, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk

from uav_corridor.bag import definitions
from uav_corridor.bag.errors import BagError, BagFormatError, UnknownMessageTypeError
from uav_corridor.bag.metadata import (
    METADATA_FILE,
    METADATA_RECORD,
    metadata_from_record,
    read_file_list,
)

LOG = logging.getLogger(__name__)
MAGIC = b"\x89MCAP0\r\n"
#: What the mcap library and the decompressors under it raise on damaged bytes (CRC and
#: UTF-8 errors are ValueErrors, lz4 raises RuntimeError, zstandard its ZstdError).
_DAMAGE: tuple[type[BaseException], ...] = (
    McapError, struct.error, ValueError, KeyError, IndexError, OverflowError, MemoryError,
    RuntimeError, zstandard.ZstdError)


class BagDamagedError(BagError):
    """A bag that could be read only in part; `problems` says what was lost."""

    def __init__(self, path: Path, problems: list[str]) -> None:
        super().__init__(f"{path}: {'; '.join(problems)}")
        self.problems = problems


@dataclass(frozen=True)
class ChannelInfo:
    """One channel (topic) of a file: its type, encodings and recorded QoS."""

    id: int
    topic: str
    type_name: str
    schema_encoding: str
    message_encoding: str
    offered_qos_profiles: str
    type_hash: str

    @property
    def decodable(self) -> bool:
        """A ROS 2 message channel this reader can deserialize."""
        return self.schema_encoding == "ros2msg" and self.message_encoding == "cdr"


class RawMessage(NamedTuple):
    """One recorded message, still CDR (times in ns since the epoch)."""

    channel: ChannelInfo
    data: bytes
    log_time_ns: int
    publish_time_ns: int

    @property
    def topic(self) -> str:
        return self.channel.topic


class BagMessage(NamedTuple):
    """(topic, message, time): a deserialized message and its log (receive) time in ns."""

    topic: str
    message: Any
    time_ns: int


@dataclass(frozen=True)
class TopicSummary:
    """A topic's entry in `bag info`."""

    name: str
    type_name: str
    message_count: int
    first_ns: int
    last_ns: int
    offered_qos_profiles: str
    serialization_format: str
    schema_encoding: str = "ros2msg"

    @property
    def rate_hz(self) -> float:
        span_s = (self.last_ns - self.first_ns) * 1e-9
        return (self.message_count - 1) / span_s if self.message_count > 1 and span_s > 0 else 0.0


@dataclass(frozen=True)
class BagSummary:
    """What `bag info` prints: files, size, times, compression, topics and problems."""

    files: tuple[Path, ...]
    size_bytes: int
    profile: str
    library: str
    ros_distro: str
    compression: tuple[str, ...]
    chunk_count: int
    message_count: int
    start_ns: int
    end_ns: int
    topics: tuple[TopicSummary, ...]
    problems: tuple[str, ...]

    @property
    def duration_ns(self) -> int:
        return self.end_ns - self.start_ns

    @property
    def complete(self) -> bool:
        return not self.problems


@dataclass
class _Tally:
    """Counts collected while summarising one or more files."""

    channels: dict[str, ChannelInfo] = field(default_factory=dict)
    counts: dict[str, int] = field(default_factory=dict)
    first: dict[str, int] = field(default_factory=dict)
    last: dict[str, int] = field(default_factory=dict)
    compression: set[str] = field(default_factory=set)
    chunks: int = 0
    profile: str = ""
    library: str = ""
    ros_distro: str = ""

    def add(self, topic: str, count: int, first_ns: int, last_ns: int) -> None:
        if count <= 0:
            return
        self.counts[topic] = self.counts.get(topic, 0) + count
        self.first[topic] = min(self.first.get(topic, first_ns), first_ns)
        self.last[topic] = max(self.last.get(topic, last_ns), last_ns)


def bag_files(path: str | Path) -> list[Path]:
    """The MCAP files of a bag path (a file, or a directory); raises BagFormatError."""
    path = Path(path)
    if path.is_file():
        return [path]
    if not path.is_dir():
        raise BagFormatError(f"no bag at '{path}'")
    if (path / METADATA_FILE).exists():
        files = [path / rel for rel in read_file_list(path)]
        missing = [str(f) for f in files if not f.is_file()]
        if missing:
            raise BagFormatError(f"bag '{path}' lists missing files: {', '.join(missing)}")
    else:
        def index(p: Path) -> tuple[int, str]:
            tail = p.stem.rsplit("_", 1)[-1]
            return (int(tail) if tail.isdigit() else -1, p.name)
        files = sorted(path.glob("*.mcap"), key=index)
    if not files:
        raise BagFormatError(f"bag directory '{path}' holds no .mcap files")
    return files


def _channel_info(channel: Channel, schemas: dict[int, Schema]) -> ChannelInfo:
    schema = schemas.get(channel.schema_id)
    return ChannelInfo(channel.id, channel.topic, schema.name if schema else "",
                       schema.encoding if schema else "", channel.message_encoding,
                       channel.metadata.get("offered_qos_profiles", ""),
                       channel.metadata.get("topic_type_hash", ""))


class BagReader:
    """Reads one bag; collects `problems` (damage) and `warnings` (skipped channels)."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.files = bag_files(self.path)
        for f in self.files:
            with f.open("rb") as handle:
                if handle.read(len(MAGIC)) != MAGIC:
                    raise BagFormatError(f"'{f}' is not an MCAP file (bad magic)")
        self.problems: list[str] = []
        self.warnings: list[str] = []
        self._warned: set[tuple[str, str]] = set()

    # --- summary (bag info) ------------------------------------------------------------------

    def summary(self) -> BagSummary:
        """Topics, counts, times, compression and problems of the whole bag."""
        tally = _Tally()
        problems: list[str] = []
        for path in self.files:
            if not self._summarise_indexed(path, tally):
                problems += self._summarise_scan(path, tally)
        topics = tuple(
            TopicSummary(name, ch.type_name, tally.counts.get(name, 0),
                         tally.first.get(name, 0), tally.last.get(name, 0),
                         ch.offered_qos_profiles, ch.message_encoding, ch.schema_encoding)
            for name, ch in sorted(tally.channels.items()))
        counted = [t for t in topics if t.message_count]
        return BagSummary(
            files=tuple(self.files), size_bytes=sum(f.stat().st_size for f in self.files),
            profile=tally.profile, library=tally.library, ros_distro=tally.ros_distro,
            compression=tuple(sorted(tally.compression)), chunk_count=tally.chunks,
            message_count=sum(t.message_count for t in topics),
            start_ns=min((t.first_ns for t in counted), default=0),
            end_ns=max((t.last_ns for t in counted), default=0),
            topics=topics, problems=tuple(problems))

    def _summarise_indexed(self, path: Path, tally: _Tally) -> bool:
        """Summarise from the summary section and message indexes; False if unusable."""
        try:
            with path.open("rb") as f:
                f.seek(-len(MAGIC), 2)
                if f.read(len(MAGIC)) != MAGIC:
                    return False
                reader = SeekingReader(f, validate_crcs=True)
                header = reader.get_header()
                summary = reader.get_summary()
                if summary is None or summary.statistics is None:
                    return False
                channels = {cid: _channel_info(ch, summary.schemas)
                            for cid, ch in summary.channels.items()}
                first: dict[int, int] = {}
                last: dict[int, int] = {}
                for chunk in summary.chunk_indexes:
                    for cid, offset in chunk.message_index_offsets.items():
                        f.seek(offset)
                        index = next(StreamReader(f, skip_magic=True).records)
                        if isinstance(index, MessageIndex) and index.records:
                            times = [t for t, _ in index.records]
                            first[cid] = min(first.get(cid, min(times)), min(times))
                            last[cid] = max(last.get(cid, max(times)), max(times))
                counts = summary.statistics.channel_message_counts
                if any(counts.get(cid, 0) and cid not in first for cid in channels):
                    return False  # no message index (an unchunked file): scan it instead
                distro = next((m.metadata.get("ROS_DISTRO", "") for m in reader.iter_metadata()
                               if m.name == METADATA_RECORD), "")
        except (OSError, *_DAMAGE):
            return False
        self._tally_header(tally, header)
        tally.ros_distro = tally.ros_distro or distro
        tally.chunks += len(summary.chunk_indexes)
        tally.compression.update(c.compression or "none" for c in summary.chunk_indexes)
        for cid, info in channels.items():
            tally.channels.setdefault(info.topic, info)
            tally.add(info.topic, counts.get(cid, 0), first.get(cid, 0), last.get(cid, 0))
        return True

    @staticmethod
    def _tally_header(tally: _Tally, header: Header) -> None:
        tally.profile = tally.profile or header.profile
        tally.library = tally.library or header.library

    def _summarise_scan(self, path: Path, tally: _Tally) -> list[str]:
        problems: list[str] = []
        for record in _scan(path, problems, tally):
            if isinstance(record, RawMessage):
                tally.add(record.topic, 1, record.log_time_ns, record.log_time_ns)
        return problems

    # --- messages ----------------------------------------------------------------------------

    def messages(self, topics: Iterable[str] | None = None, start_ns: int | None = None
                 ) -> Iterator[RawMessage]:
        """Every recoverable message (optionally of some topics, from a log time on), in file
        order; damage is appended to `problems`."""
        wanted = set(topics) if topics is not None else None
        for path in self.files:
            tally = _Tally()
            for record in _scan(path, self.problems, tally):
                if not isinstance(record, RawMessage):
                    continue
                if wanted is not None and record.topic not in wanted:
                    continue
                if start_ns is not None and record.log_time_ns < start_ns:
                    continue
                yield record

    def message_class(self, channel: ChannelInfo) -> type | None:
        """The Python class of a channel's messages, or None (warned once) when unusable."""
        reason = ""
        if not channel.decodable:
            reason = (f"schema encoding '{channel.schema_encoding}' / message encoding "
                      f"'{channel.message_encoding}' is not ros2msg/cdr")
        else:
            try:
                return definitions.message_class(channel.type_name)
            except UnknownMessageTypeError as exc:
                reason = str(exc)
        self.warn(channel.topic, f"skipping topic '{channel.topic}': {reason}")
        return None

    def warn(self, key: str, text: str) -> None:
        """Log a warning once per (key, text)."""
        if (key, text) not in self._warned:
            self._warned.add((key, text))
            self.warnings.append(text)
            LOG.warning("%s", text)

    def read(self, topics: Iterable[str] | None = None, start_ns: int | None = None
             ) -> Iterator[BagMessage]:
        """Deserialized messages (topic, message, log time ns); unknown types are skipped."""
        from rclpy.serialization import deserialize_message

        classes: dict[ChannelInfo, type | None] = {}
        for raw in self.messages(topics, start_ns):
            if raw.channel not in classes:
                classes[raw.channel] = self.message_class(raw.channel)
            cls = classes[raw.channel]
            if cls is None:
                continue
            try:
                message = deserialize_message(raw.data, cls)
            except Exception as exc:  # rclpy raises its own C-level error types
                self.problems.append(f"undecodable {raw.channel.type_name} on '{raw.topic}' "
                                     f"at {raw.log_time_ns} ns: {exc}")
                continue
            yield BagMessage(raw.topic, message, raw.log_time_ns)


def read_messages(path: str | Path, topics: Iterable[str] | None = None,
                  start_offset_s: float = 0.0, strict: bool = False) -> Iterator[BagMessage]:
    """In-process replay without DDS: (topic, message, time_ns) for every message of a bag.

    `start_offset_s` skips the first seconds. With `strict`, a damaged bag raises
    BagDamagedError after everything recoverable was yielded; otherwise its problems are
    logged as warnings.
    """
    reader = BagReader(path)
    start_ns = None
    if start_offset_s > 0:
        start_ns = reader.summary().start_ns + round(start_offset_s * 1e9)
    yield from reader.read(topics, start_ns)
    if reader.problems:
        if strict:
            raise BagDamagedError(reader.path, reader.problems)
        for problem in reader.problems:
            LOG.warning("%s", problem)


def _cut_record(path: Path, fd: int, position: int, size: int) -> str | None:
    """Why the record at `position` cannot be read whole, or None when it can."""
    head = os.pread(fd, 9, position)
    if len(head) < 9:
        return (f"{path.name}: truncated: the file ends at byte {size} without its summary "
                "and footer (writer killed or file cut?); every complete chunk was recovered")
    opcode, length = head[0], int.from_bytes(head[1:], "little")
    try:
        name = Opcode(opcode).name
    except ValueError:
        return (f"{path.name}: unreadable data at byte {position} of {size} (no MCAP record "
                f"starts with 0x{opcode:02x}); the rest of the file is lost")
    if position + 9 + length > size:
        return (f"{path.name}: truncated: the file ends inside a {name} record at byte "
                f"{position} ({length} bytes declared, {size - position - 9} present; writer "
                "killed or file cut?); every complete chunk before it was recovered")
    return None


class _Records:
    """The schemas and channels seen so far in one file; turns records into RawMessages."""

    def __init__(self, path: Path, problems: list[str], tally: _Tally) -> None:
        self.path, self.problems, self.tally = path, problems, tally
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, ChannelInfo] = {}
        self.orphans: set[int] = set()

    def take(self, item: object) -> RawMessage | None:
        if isinstance(item, Message):
            channel = self.channels.get(item.channel_id)
            if channel is not None:
                return RawMessage(channel, item.data, item.log_time, item.publish_time)
            if item.channel_id not in self.orphans:
                self.orphans.add(item.channel_id)
                self.problems.append(f"{self.path.name}: messages of channel {item.channel_id} "
                                     "whose channel record was lost are skipped")
        elif isinstance(item, Schema):
            self.schemas[item.id] = item
        elif isinstance(item, Channel):
            info = _channel_info(item, self.schemas)
            self.channels[item.id] = info
            self.tally.channels.setdefault(info.topic, info)
        elif isinstance(item, Header):
            BagReader._tally_header(self.tally, item)
        elif isinstance(item, Metadata) and item.name == METADATA_RECORD:
            self.tally.ros_distro = (item.metadata.get("ROS_DISTRO")
                                     or metadata_from_record(item.metadata).get("ros_distro")
                                     or self.tally.ros_distro)
        return None


def _scan(path: Path, problems: list[str], tally: _Tally) -> Iterator[RawMessage]:
    """Read one file record by record, recovering from damage (see the module docstring)."""
    size = path.stat().st_size
    state = _Records(path, problems, tally)
    with path.open("rb") as f:
        records = StreamReader(f, emit_chunks=True, validate_crcs=True,
                               record_size_limit=size).records
        position, footer_seen = len(MAGIC), False
        while True:
            cut = None if footer_seen else _cut_record(path, f.fileno(), position, size)
            if cut:
                problems.append(cut)
                return
            try:
                record = next(records)
            except StopIteration:
                break
            except (EndOfFile, *_DAMAGE) as exc:
                problems.append(f"{path.name}: unreadable data at byte {position} of {size} "
                                f"({type(exc).__name__}: {exc}); the rest of the file is lost")
                return
            start, position = position, f.tell()
            inner: list[Any] = [record]
            if isinstance(record, Chunk):
                tally.chunks += 1
                tally.compression.add(record.compression or "none")
                try:
                    inner = breakup_chunk(record, validate_crc=True)
                except _DAMAGE as exc:
                    problems.append(f"{path.name}: chunk at byte {start} is damaged "
                                    f"({type(exc).__name__}: {exc}); its messages are lost")
                    continue
            footer_seen = footer_seen or isinstance(record, Footer)
            for item in inner:
                message = state.take(item)
                if message is not None:
                    yield message
        position = f.tell()
        if position < size:
            problems.append(f"{path.name}: {size - position} bytes of unexpected data after "
                            f"the end of the MCAP data at byte {position}; all messages before "
                            "were recovered")
