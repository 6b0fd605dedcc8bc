"""rosbag2's bag metadata (`metadata.yaml` of a bag directory, `rosbag2` record in each file).

Version 9 of the layout (ROS 2 Jazzy): per topic its name, type, serialization format, the
offered QoS profiles as a YAML string (see `uav_corridor.bag.qos`), the type hash and the
message count; per file its path, start, duration and count. `ros2 bag info/play` reads a bag
directory through this file; the copy inside each MCAP file (metadata record "rosbag2", key
"serialized_metadata") lets a single file be opened on its own.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from uav_corridor.bag.errors import BagFormatError

METADATA_VERSION = 9
ROS_DISTRO = "jazzy"
STORAGE_ID = "mcap"
METADATA_FILE = "metadata.yaml"
METADATA_RECORD = "rosbag2"


@dataclass(frozen=True)
class TopicRecord:
    """What the metadata says about one topic."""

    name: str
    type_name: str
    offered_qos_profiles: str
    type_hash: str
    message_count: int
    serialization_format: str = "cdr"


@dataclass(frozen=True)
class FileRecord:
    """What the metadata says about one file of the bag (times in ns since the epoch)."""

    path: str
    start_ns: int
    duration_ns: int
    message_count: int


def bag_metadata(topics: Sequence[TopicRecord], files: Sequence[FileRecord]
                 ) -> dict[str, Any]:
    """The `rosbag2_bagfile_information` mapping of a bag made of `files`."""
    starts = [f.start_ns for f in files if f.message_count]
    ends = [f.start_ns + f.duration_ns for f in files if f.message_count]
    start_ns = min(starts) if starts else 0
    return {
        "version": METADATA_VERSION,
        "storage_identifier": STORAGE_ID,
        "duration": {"nanoseconds": (max(ends) - start_ns) if ends else 0},
        "starting_time": {"nanoseconds_since_epoch": start_ns},
        "message_count": sum(f.message_count for f in files),
        "topics_with_message_count": [
            {"topic_metadata": {"name": t.name, "type": t.type_name,
                                "serialization_format": t.serialization_format,
                                "offered_qos_profiles": t.offered_qos_profiles,
                                "type_description_hash": t.type_hash},
             "message_count": t.message_count} for t in topics],
        # MCAP compresses chunks itself; rosbag2's file/message compression stays off.
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [f.path for f in files],
        "files": [{"path": f.path,
                   "starting_time": {"nanoseconds_since_epoch": f.start_ns},
                   "duration": {"nanoseconds": f.duration_ns},
                   "message_count": f.message_count} for f in files],
        "custom_data": {"recorded_by": "uav_corridor"},
        "ros_distro": ROS_DISTRO,
    }


def dump_metadata(info: dict[str, Any], wrapped: bool = True) -> str:
    """YAML text of a metadata mapping: under `rosbag2_bagfile_information:` for
    metadata.yaml, bare for the `serialized_metadata` record inside a file."""
    return yaml.safe_dump({"rosbag2_bagfile_information": info} if wrapped else info,
                          sort_keys=False)


def write_metadata_file(directory: Path, info: dict[str, Any]) -> None:
    """Write `metadata.yaml` atomically (a crash never leaves half a file)."""
    tmp = directory / f".{METADATA_FILE}.tmp"
    tmp.write_text(dump_metadata(info))
    tmp.replace(directory / METADATA_FILE)


def read_file_list(directory: Path) -> list[str]:
    """Relative paths of a bag directory's files, from metadata.yaml; raises BagFormatError."""
    path = directory / METADATA_FILE
    try:
        data = yaml.safe_load(path.read_text())
        paths = data["rosbag2_bagfile_information"]["relative_file_paths"]
    except (OSError, yaml.YAMLError, TypeError, KeyError) as exc:
        raise BagFormatError(f"cannot read {path}: {exc}") from None
    if not isinstance(paths, list) or not all(isinstance(p, str) for p in paths):
        raise BagFormatError(f"{path}: relative_file_paths is not a list of paths")
    return paths


def metadata_from_record(data: dict[str, str]) -> dict[str, Any]:
    """The mapping inside a file's `rosbag2` metadata record ({} when it has none)."""
    text = data.get("serialized_metadata", "")
    if not text:
        return {}
    try:
        parsed = yaml.safe_load(text)
        return dict(parsed.get("rosbag2_bagfile_information", parsed))
    except (yaml.YAMLError, AttributeError, TypeError, ValueError):
        return {}
