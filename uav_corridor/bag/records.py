"""What the bag readers hand out: channels, raw and deserialized messages, summaries.

Shared by the MCAP scanner (`bag.mcap_scan`), the sqlite3 storage (`bag.sqlite`) and the
`BagReader` facade (`bag.reader`); plain frozen dataclasses and tuples, no I/O.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

#: Schema encodings whose channels carry ROS 2 messages (rosbag2 writes ros2msg or ros2idl;
#: sqlite3 bags before Iron carry no definition at all, hence "").
ROS2_SCHEMAS = frozenset({"ros2msg", "ros2idl", ""})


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
        """A ROS 2 message channel (CDR) whose type the reader can look up by name."""
        return self.message_encoding == "cdr" and self.schema_encoding in ROS2_SCHEMAS


class RawMessage(NamedTuple):
    """One recorded message, CDR (decompressed when the bag compresses messages), times in
    ns since the epoch."""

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
    #: MCAP chunk compressions ("zstd", "lz4", "none"); empty for sqlite3
    compression: tuple[str, ...]
    chunk_count: int
    message_count: int
    start_ns: int
    end_ns: int
    topics: tuple[TopicSummary, ...]
    problems: tuple[str, ...]
    storage_id: str = "mcap"
    #: rosbag2's compression: mode "" / "message" / "file" and its format ("zstd", "lz4")
    compression_mode: str = ""
    compression_format: str = ""
    #: the metadata's custom_data (the recorder's gap and drop figures among them)
    custom_data: Mapping[str, str] = field(default_factory=dict)

    @property
    def duration_ns(self) -> int:
        return self.end_ns - self.start_ns

    @property
    def complete(self) -> bool:
        return not self.problems


@dataclass
class Tally:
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
    compression_mode: str = ""
    compression_format: str = ""
    custom_data: dict[str, str] = field(default_factory=dict)

    def add(self, topic: str, count: int, first_ns: int, last_ns: int) -> None:
        if count <= 0:
            return
        self.counts[topic] = self.counts.get(topic, 0) + count
        self.first[topic] = min(self.first.get(topic, first_ns), first_ns)
        self.last[topic] = max(self.last.get(topic, last_ns), last_ns)

    def take_metadata(self, ros_distro: str, compression_mode: str, compression_format: str,
                      custom_data: Mapping[str, str]) -> None:
        """What a rosbag2 metadata record or metadata.yaml says. Later sources override
        custom_data: a split bag's last file holds the recording's final figures, and the
        directory's metadata.yaml (taken last) the whole bag's."""
        self.ros_distro = ros_distro or self.ros_distro
        if compression_mode:
            self.compression_mode, self.compression_format = compression_mode, compression_format
        self.custom_data.update(custom_data)
