"""Write MCAP bags in the rosbag2 layout with the `mcap` library.

A bag is either one `.mcap` file or, like `ros2 bag record -o NAME`, a directory `NAME/` with
`NAME_0.mcap`, `NAME_1.mcap`, ... (split by size or duration) and `metadata.yaml`. Each file:
profile `ros2`; one schema per type (encoding `ros2msg`, full definition from
`uav_corridor.bag.definitions`); one channel per topic (message encoding `cdr`, metadata
`offered_qos_profiles` and `topic_type_hash`); chunked with zstd, lz4 or no compression,
chunk CRCs on; a `rosbag2` metadata record and the summary are written when the file is
closed.

Crash safety: the file is written without a user-space buffer, so everything the writer has
handed over (the header and every finished chunk) is in the file even when the process is
killed with SIGKILL; the open chunk is handed over when it is full or older than
`max_chunk_age_s` (`flush_stale`). A reader recovers all complete chunks of such a file.
"""

from __future__ import annotations

import os
import struct
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import Any

from mcap.writer import LIBRARY_IDENTIFIER, CompressionType
from mcap.writer import Writer as McapWriter

from uav_corridor import __version__
from uav_corridor.bag import definitions, serialization
from uav_corridor.bag.errors import BagConfigError, BagWriteError
from uav_corridor.bag.metadata import (
    METADATA_RECORD,
    ROS_DISTRO,
    FileRecord,
    TopicRecord,
    bag_metadata,
    dump_metadata,
    write_metadata_file,
)

COMPRESSIONS: dict[str, CompressionType] = {
    "zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
LIBRARY = f"uav_corridor/{__version__}; {LIBRARY_IDENTIFIER}"
_STAMP = struct.Struct("<iI")
_STAMP_BE = struct.Struct(">iI")


def header_stamp_ns(cdr: bytes) -> int | None:
    """The header stamp of a CDR message whose first field is a std_msgs/Header.

    Hand-written because it only needs 12 bytes: after the 4-byte encapsulation header
    (byte 1 = 1 little endian, 0 big endian) come `int32 sec` and `uint32 nanosec`.
    """
    if len(cdr) < 12:
        return None
    fmt = _STAMP if cdr[1] & 1 else _STAMP_BE
    sec, nanosec = fmt.unpack_from(cdr, 4)
    return sec * 1_000_000_000 + nanosec


@dataclass(frozen=True)
class WriterOptions:
    """How a bag is chunked, compressed and split."""

    compression: str = "zstd"
    chunk_size_bytes: int = 1 << 20
    #: an unfinished chunk older than this is written out by `flush_stale` [s]
    max_chunk_age_s: float = 1.0
    #: start a new file when the current one reaches this size (0 = never) [bytes]
    max_file_size_bytes: int = 0
    #: start a new file when the current one spans this much log time (0 = never) [s]
    max_file_duration_s: float = 0.0

    def __post_init__(self) -> None:
        if self.compression not in COMPRESSIONS:
            raise BagConfigError(f"compression '{self.compression}' is not one of "
                                 f"{sorted(COMPRESSIONS)}")
        if self.chunk_size_bytes < 1024:
            raise BagConfigError(f"chunk_size_bytes {self.chunk_size_bytes} is below 1024")
        if self.max_file_size_bytes < 0 or self.max_file_duration_s < 0:
            raise BagConfigError("split limits must be >= 0 (0 = no split)")
        if self.max_chunk_age_s <= 0:
            raise BagConfigError(f"max_chunk_age_s {self.max_chunk_age_s} must be > 0")

    @property
    def splits(self) -> bool:
        return self.max_file_size_bytes > 0 or self.max_file_duration_s > 0


def check_output(path: Path, options: WriterOptions) -> None:
    """Raise BagConfigError / BagWriteError when a bag cannot be written at `path`."""
    if path.suffix == ".mcap":
        if options.splits:
            raise BagConfigError(f"cannot split into a single file '{path}': give a bag "
                                 "directory (a path without .mcap) to split")
        if path.exists():
            raise BagWriteError(f"output '{path}' already exists")
    elif path.exists() and (not path.is_dir() or any(path.iterdir())):
        raise BagWriteError(f"output '{path}' already exists")


class _UnbufferedSink:
    """A write-only file without a user-space buffer (see the module note on crashes)."""

    def __init__(self, path: Path) -> None:
        try:
            self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        except OSError as exc:
            raise BagWriteError(f"cannot create {path}: {exc.strerror}") from None
        self._pos = 0

    def write(self, data: bytes) -> int:
        view = memoryview(data)
        while view:
            written = os.write(self._fd, view)
            view = view[written:]
        self._pos += len(data)
        return len(data)

    def tell(self) -> int:
        return self._pos

    def flush(self) -> None:
        """Nothing is buffered here."""

    def close(self) -> None:
        os.close(self._fd)


@dataclass
class _Topic:
    name: str
    type_name: str
    qos_yaml: str
    type_hash: str
    count: int = 0


@dataclass
class _OpenFile:
    """The MCAP file being written and what goes into its metadata."""

    path: Path
    sink: _UnbufferedSink
    writer: McapWriter
    schema_ids: dict[str, int] = field(default_factory=dict)
    channel_ids: dict[str, int] = field(default_factory=dict)
    counts: dict[str, int] = field(default_factory=dict)
    start_ns: int = 0
    end_ns: int = 0
    pending_bytes: int = 0
    pending_since_s: float | None = None

    @property
    def message_count(self) -> int:
        return sum(self.counts.values())

    def record(self, relative_to: Path) -> FileRecord:
        count = self.message_count
        return FileRecord(str(self.path.relative_to(relative_to)), self.start_ns if count else 0,
                          self.end_ns - self.start_ns if count else 0, count)


class BagWriter:
    """Writes serialized (CDR) messages to a bag; not thread-safe (one writer thread)."""

    def __init__(self, path: str | Path, options: WriterOptions | None = None,
                 custom_data: Callable[[], Mapping[str, str]] | None = None) -> None:
        """`custom_data` is asked for the metadata's custom_data each time a file's
        metadata is written (at each split and at the end)."""
        self.options = options or WriterOptions()
        self._custom_data = custom_data
        self.path = Path(path)
        self.single_file = self.path.suffix == ".mcap"
        check_output(self.path, self.options)
        self._root = self.path.parent if self.single_file else self.path
        try:
            self._root.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise BagWriteError(f"cannot create {self._root}: {exc.strerror}") from None
        self._topics: dict[str, _Topic] = {}
        self._closed_files: list[FileRecord] = []
        self._closed = False
        self._file = self._open_file()

    # --- topics and messages -----------------------------------------------------------------

    def add_topic(self, topic: str, type_name: str, offered_qos_profiles: str = "",
                  type_hash: str | None = None) -> None:
        """Declare a topic before writing to it (idempotent for the same type).

        Raises DefinitionNotFoundError when the type's .msg definition is not installed and
        BagWriteError when the topic was declared with another type.
        """
        full = definitions.normalize_type_name(type_name)
        known = self._topics.get(topic)
        if known is not None:
            if known.type_name != full:
                raise BagWriteError(f"topic '{topic}' already recorded as {known.type_name}, "
                                    f"not {full}")
            return
        definitions.message_definition(full)  # fail before anything is written
        self._topics[topic] = _Topic(topic, full, offered_qos_profiles,
                                     definitions.type_hash(full) if type_hash is None
                                     else type_hash)
        self._register(self._file, self._topics[topic])

    def write(self, topic: str, data: bytes, log_time_ns: int,
              publish_time_ns: int | None = None) -> None:
        """Append one CDR message; log time = receive time, publish time = header stamp."""
        if self._closed:
            raise BagWriteError("bag writer is closed")
        info = self._topics.get(topic)
        if info is None:
            raise BagWriteError(f"topic '{topic}' was not added before writing")
        self._maybe_split(log_time_ns, len(data))
        f = self._file
        before = f.sink.tell()
        channel = f.channel_ids[topic]
        sequence = f.counts.get(topic, 0) + 1
        try:
            f.writer.add_message(channel_id=channel, log_time=log_time_ns, data=data,
                                 publish_time=log_time_ns if publish_time_ns is None
                                 else publish_time_ns, sequence=sequence)
        except OSError as exc:
            raise BagWriteError(f"cannot write {f.path}: {exc.strerror}") from None
        f.counts[topic] = sequence
        info.count += 1
        if f.message_count == 1:
            f.start_ns = f.end_ns = log_time_ns
        f.start_ns = min(f.start_ns, log_time_ns)
        f.end_ns = max(f.end_ns, log_time_ns)
        if f.sink.tell() != before:  # the library wrote a full chunk out
            f.pending_bytes, f.pending_since_s = 0, None
        else:
            f.pending_bytes += len(data)
            if f.pending_since_s is None:
                f.pending_since_s = time.monotonic()

    def write_message(self, topic: str, message: Any, log_time_ns: int,
                      publish_time_ns: int | None = None) -> None:
        """Serialize a message object (rclpy) and write it, adding its topic on first use."""
        cls = type(message)
        if topic not in self._topics:
            self.add_topic(topic, definitions.type_name_of(cls))
        data = serialization.serialize(message)
        if publish_time_ns is None and definitions.has_header(cls):
            publish_time_ns = header_stamp_ns(data)
        self.write(topic, data, log_time_ns, publish_time_ns)

    def flush_stale(self) -> bool:
        """Write out the open chunk when it is older than max_chunk_age_s; True if it did."""
        f = self._file
        if self._closed or f.pending_since_s is None:
            return False
        if time.monotonic() - f.pending_since_s < self.options.max_chunk_age_s:
            return False
        f.writer.flush()
        f.pending_bytes, f.pending_since_s = 0, None
        return True

    # --- files -------------------------------------------------------------------------------

    @property
    def files(self) -> list[Path]:
        """The files written so far (the last one may still be open)."""
        done = [self._root / r.path for r in self._closed_files]
        return done if self._closed else [*done, self._file.path]

    @property
    def message_count(self) -> int:
        return sum(t.count for t in self._topics.values())

    def topic_counts(self) -> dict[str, int]:
        return {name: t.count for name, t in self._topics.items()}

    def close(self) -> None:
        """Finish the open file (summary, metadata) and write metadata.yaml; idempotent."""
        if self._closed:
            return
        self._finish_file(self._file)
        self._closed = True
        if not self.single_file:
            write_metadata_file(self._root, self._metadata(self._closed_files, None))

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    def _file_path(self, index: int) -> Path:
        if self.single_file:
            return self.path
        return self.path / f"{self.path.name}_{index}.mcap"

    def _open_file(self) -> _OpenFile:
        path = self._file_path(len(self._closed_files))
        sink = _UnbufferedSink(path)
        writer = McapWriter(sink, chunk_size=self.options.chunk_size_bytes,
                            compression=COMPRESSIONS[self.options.compression],
                            enable_crcs=True)
        writer.start(profile="ros2", library=LIBRARY)
        opened = _OpenFile(path, sink, writer)
        for topic in self._topics.values():
            self._register(opened, topic)
        return opened

    def _register(self, f: _OpenFile, topic: _Topic) -> None:
        schema_id = f.schema_ids.get(topic.type_name)
        if schema_id is None:
            text = definitions.message_definition(topic.type_name)
            schema_id = f.writer.register_schema(topic.type_name, "ros2msg", text.encode())
            f.schema_ids[topic.type_name] = schema_id
        f.channel_ids[topic.name] = f.writer.register_channel(
            topic.name, "cdr", schema_id,
            {"offered_qos_profiles": topic.qos_yaml, "topic_type_hash": topic.type_hash})

    def _maybe_split(self, log_time_ns: int, size: int) -> None:
        f, opts = self._file, self.options
        if not opts.splits or f.message_count == 0:
            return
        too_big = opts.max_file_size_bytes > 0 and (
            f.sink.tell() + f.pending_bytes + size > opts.max_file_size_bytes)
        too_long = opts.max_file_duration_s > 0 and (
            log_time_ns - f.start_ns >= opts.max_file_duration_s * 1e9)
        if too_big or too_long:
            self._finish_file(f)
            self._file = self._open_file()
            write_metadata_file(self._root, self._metadata(self._closed_files, None))

    def _metadata(self, files: list[FileRecord], only: _OpenFile | None) -> dict[str, Any]:
        topics = [TopicRecord(t.name, t.type_name, t.qos_yaml, t.type_hash,
                              only.counts.get(t.name, 0) if only else t.count)
                  for t in self._topics.values()]
        return bag_metadata(topics, files, self._custom_data() if self._custom_data else None)

    def _finish_file(self, f: _OpenFile) -> None:
        record = f.record(self._root)
        try:
            meta = dump_metadata(self._metadata([record], f), wrapped=False)
            f.writer.add_metadata(METADATA_RECORD, {"serialized_metadata": meta,
                                                    "ROS_DISTRO": ROS_DISTRO})
            f.writer.finish()
        except OSError as exc:
            raise BagWriteError(f"cannot finish {f.path}: {exc.strerror}") from None
        finally:
            f.sink.close()
        self._closed_files.append(record)
