"""Read rosbag2 bags: MCAP (ours, rosbag2's, any `ros2` profile file) and sqlite3, with
rosbag2's message or file compression, and recover what a damaged MCAP file still holds.

`BagReader(path)` opens a `.mcap` or `.db3` file (also `.mcap.zstd` / `.db3.zstd`, rosbag2's
file compression), or a bag directory (files from `metadata.yaml`, else every storage file by
its `_N` index). What a file is comes from its first bytes, not its name. `summary()` is
`bag info`. `messages()` yields the raw CDR messages in file order (= receive order for
bags written by a recorder; log-time order for sqlite3), decompressed when the bag
compresses messages; `read()` and `read_messages()` also deserialize them with rclpy,
without any DDS.

MCAP files go through `bag.mcap_scan` (the `mcap` library, CRCs validated, recovery of
truncated files and damaged chunks: `rosbags` refuses such files outright, see
docs/bags.md); sqlite3 files through `bag.sqlite` (`rosbags`). Each problem is a one-line
string in `reader.problems` and in the summary. Channels whose encoding is not CDR or whose
type is not installed are skipped with a warning (`warnings`).
"""

from __future__ import annotations

import logging
from collections.abc import Iterable, Iterator
from contextlib import ExitStack, closing
from pathlib import Path

from uav_corridor.bag import definitions, serialization
from uav_corridor.bag.compression import (
    DECOMPRESSION_ERRORS,
    FileDecompressor,
    decompress_message,
    file_kind,
    message_compression,
)
from uav_corridor.bag.errors import BagError, BagFormatError, UnknownMessageTypeError
from uav_corridor.bag.mcap_scan import MAGIC, scan, summarise_indexed, summarise_scan
from uav_corridor.bag.metadata import METADATA_FILE, BagInfo, read_metadata_file
from uav_corridor.bag.records import (
    BagMessage,
    BagSummary,
    ChannelInfo,
    RawMessage,
    Tally,
    TopicSummary,
)
from uav_corridor.bag.sqlite import SqliteFile

__all__ = ["MAGIC", "BagDamagedError", "BagMessage", "BagReader", "BagSummary", "ChannelInfo",
           "RawMessage", "TopicSummary", "bag_files", "read_messages"]

LOG = logging.getLogger(__name__)
#: storage file names a directory without metadata.yaml is searched for
_PATTERNS = ("*.mcap", "*.db3", "*.mcap.zstd", "*.db3.zstd")


class BagDamagedError(BagError):
    """A bag that could be read only in part; `problems` says what was lost."""

    def __init__(self, path: Path, problems: list[str]) -> None:
        super().__init__(f"{path}: {'; '.join(problems)}")
        self.problems = problems


def _index(p: Path) -> tuple[int, str]:
    tail = p.name.split(".", 1)[0].rsplit("_", 1)[-1]
    return (int(tail) if tail.isdigit() else -1, p.name)


def bag_files(path: str | Path) -> list[Path]:
    """The storage files of a bag path (a file, or a directory); raises BagFormatError."""
    path = Path(path)
    if path.is_file():
        return [path]
    if not path.is_dir():
        raise BagFormatError(f"no bag at '{path}'")
    if (path / METADATA_FILE).exists():
        # rosbag2 before version 4 stored paths with the bag's directory in front
        files = [path / rel if (path / rel).is_file() else path / Path(rel).name
                 for rel in read_metadata_file(path).relative_file_paths]
        missing = [str(f) for f in files if not f.is_file()]
        if missing:
            raise BagFormatError(f"bag '{path}' lists missing files: {', '.join(missing)}")
    else:
        files = sorted({f for pattern in _PATTERNS for f in path.glob(pattern)}, key=_index)
    if not files:
        raise BagFormatError(f"bag directory '{path}' holds no .mcap or .db3 files")
    return files


class BagReader:
    """Reads one bag; collects `problems` (damage) and `warnings` (skipped channels)."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.files = bag_files(self.path)
        self.info = (read_metadata_file(self.path) if self.path.is_dir()
                     and (self.path / METADATA_FILE).exists() else BagInfo())
        self._decompressor = FileDecompressor()
        self.file_compressed = False
        #: (kind, readable path) of every file: "mcap" or "sqlite3"
        self.storage: list[tuple[str, Path]] = []
        for f in self.files:
            kind, readable = file_kind(f), f
            if kind == "zstd":
                self.file_compressed = True
                readable = self._decompressor.decompress(f)
                kind = file_kind(readable)
                if not kind:
                    raise BagFormatError(
                        f"'{f}' is a zstd file-compressed file, but what it holds is not an "
                        "MCAP file (bad magic) nor a sqlite3 one (damaged or cut stream?)")
            if not kind:
                raise BagFormatError(
                    f"'{f}' is not an MCAP file (bad magic), nor a rosbag2 sqlite3 (.db3) or "
                    "zstd file-compressed (.mcap.zstd, .db3.zstd) one")
            self.storage.append((kind, readable))
        self.problems: list[str] = []
        self.warnings: list[str] = []
        self._warned: set[tuple[str, str]] = set()

    # --- summary (bag info) ------------------------------------------------------------------

    def summary(self) -> BagSummary:
        """Topics, counts, times, compression and problems of the whole bag."""
        tally = Tally()
        problems: list[str] = []
        for kind, path in self.storage:
            if kind == "sqlite3":
                with closing(SqliteFile(path)) as db:
                    problems += db.summarise(tally)
            elif not summarise_indexed(path, tally):
                problems += summarise_scan(path, tally)
        info = self.info
        tally.take_metadata(info.ros_distro, info.compression_mode, info.compression_format,
                            info.custom_data)
        if self.file_compressed and not tally.compression_mode:
            tally.compression_mode, tally.compression_format = "file", "zstd"
        if not tally.compression_mode:
            sniffed = self._first_message_compression()
            if sniffed:
                tally.compression_mode, tally.compression_format = "message", sniffed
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
            topics=topics, problems=tuple(problems),
            storage_id=", ".join(sorted({kind for kind, _ in self.storage})),
            compression_mode=tally.compression_mode,
            compression_format=tally.compression_format,
            custom_data=dict(tally.custom_data))

    def _first_message_compression(self) -> str:
        for raw in self._stored(None, None, []):
            return message_compression(raw.data)
        return ""

    # --- messages ----------------------------------------------------------------------------

    def _stored(self, wanted: set[str] | None, start_ns: int | None, problems: list[str]
                ) -> Iterator[RawMessage]:
        """Messages as stored (maybe compressed), filtered by topic and log time."""
        for kind, path in self.storage:
            with ExitStack() as stack:
                if kind == "sqlite3":
                    db = stack.enter_context(closing(SqliteFile(path)))
                    records: Iterator[RawMessage] = db.messages(problems)
                else:
                    records = scan(path, problems, Tally())
                for record in records:
                    if wanted is not None and record.topic not in wanted:
                        continue
                    if start_ns is not None and record.log_time_ns < start_ns:
                        continue
                    yield record

    def messages(self, topics: Iterable[str] | None = None, start_ns: int | None = None
                 ) -> Iterator[RawMessage]:
        """Every recoverable message (optionally of some topics, from a log time on), in file
        order, CDR (decompressed); damage is appended to `problems`."""
        wanted = set(topics) if topics is not None else None
        for record in self._stored(wanted, start_ns, self.problems):
            if message_compression(record.data):
                try:
                    record = record._replace(data=decompress_message(record.data))
                except DECOMPRESSION_ERRORS as exc:
                    self.problems.append(
                        f"compressed {record.channel.type_name} on '{record.topic}' at "
                        f"{record.log_time_ns} ns cannot be decompressed ({exc}); skipped")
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
        classes: dict[ChannelInfo, type | None] = {}
        for raw in self.messages(topics, start_ns):
            if raw.channel not in classes:
                classes[raw.channel] = self.message_class(raw.channel)
            cls = classes[raw.channel]
            if cls is None:
                continue
            try:
                message = serialization.deserialize(raw.data, cls)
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
