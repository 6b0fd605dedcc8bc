"""The MCAP storage: summaries from the index, and a record-by-record scan that recovers what
a damaged file still holds (the `mcap` library's stream reader, CRCs validated).

Before each record the scan checks that its declared length fits in the file:

- a file cut inside a record (copy interrupted, recorder killed mid-write) keeps everything
  before the cut; one that ends between records (recorder killed) keeps everything;
- a chunk failing its CRC or its decompression is skipped and the scan goes on;
- bytes after the footer and closing magic (garbage appended) are reported;
- garbage where a record should start ends the scan.

Each problem is one line appended to the caller's list. The `mcap` library has no recovery
mode of its own (its readers stop at the first bad record), hence this scan.
"""

from __future__ import annotations

import os
import struct
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import zstandard
from mcap.exceptions import EndOfFile, McapError
from mcap.opcode import Opcode
from mcap.reader import SeekingReader
from mcap.records import Channel, Chunk, Footer, Header, Message, MessageIndex, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk

from uav_corridor.bag.compression import MCAP_MAGIC
from uav_corridor.bag.metadata import METADATA_RECORD, metadata_from_record
from uav_corridor.bag.records import ChannelInfo, RawMessage, Tally

MAGIC = MCAP_MAGIC
#: What the mcap library and the decompressors under it raise on damaged bytes (CRC and
#: UTF-8 errors are ValueErrors, lz4 raises RuntimeError, zstandard its ZstdError).
DAMAGE: tuple[type[BaseException], ...] = (
    McapError, struct.error, ValueError, KeyError, IndexError, OverflowError, MemoryError,
    RuntimeError, zstandard.ZstdError)


def channel_info(channel: Channel, schemas: dict[int, Schema]) -> ChannelInfo:
    schema = schemas.get(channel.schema_id)
    return ChannelInfo(channel.id, channel.topic, schema.name if schema else "",
                       schema.encoding if schema else "", channel.message_encoding,
                       channel.metadata.get("offered_qos_profiles", ""),
                       channel.metadata.get("topic_type_hash", ""))


def take_header(tally: Tally, header: Header) -> None:
    tally.profile = tally.profile or header.profile
    tally.library = tally.library or header.library


def take_metadata_record(tally: Tally, record: Metadata) -> None:
    if record.name == METADATA_RECORD:
        info = metadata_from_record(record.metadata)
        tally.take_metadata(info.ros_distro, info.compression_mode, info.compression_format,
                            info.custom_data)


def summarise_indexed(path: Path, tally: Tally) -> bool:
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
            channels = {cid: channel_info(ch, summary.schemas)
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
            records = list(reader.iter_metadata())
    except (OSError, *DAMAGE):
        return False
    take_header(tally, header)
    for record in records:
        take_metadata_record(tally, record)
    tally.chunks += len(summary.chunk_indexes)
    tally.compression.update(c.compression or "none" for c in summary.chunk_indexes)
    for cid, info in channels.items():
        tally.channels.setdefault(info.topic, info)
        tally.add(info.topic, counts.get(cid, 0), first.get(cid, 0), last.get(cid, 0))
    return True


def summarise_scan(path: Path, tally: Tally) -> list[str]:
    """Summarise by reading every record; returns the problems found."""
    problems: list[str] = []
    for record in scan(path, problems, tally):
        tally.add(record.topic, 1, record.log_time_ns, record.log_time_ns)
    return problems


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

    def __init__(self, path: Path, problems: list[str], tally: Tally) -> None:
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
            info = channel_info(item, self.schemas)
            self.channels[item.id] = info
            self.tally.channels.setdefault(info.topic, info)
        elif isinstance(item, Header):
            take_header(self.tally, item)
        elif isinstance(item, Metadata):
            take_metadata_record(self.tally, item)
        return None


def scan(path: Path, problems: list[str], tally: Tally) -> Iterator[RawMessage]:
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
            except (EndOfFile, *DAMAGE) as exc:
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
                except DAMAGE as exc:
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
