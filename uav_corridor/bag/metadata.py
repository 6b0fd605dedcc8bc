"""rosbag2's bag metadata (`metadata.yaml` of a bag directory, `rosbag2` record in each file).

Version 9 of the layout, exactly as rosbag2 on Jazzy encodes and decodes it
(`rosbag2_storage/yaml.hpp`, `qos.cpp`): per topic its name, type, serialization format, the
offered QoS profiles as a YAML *list* of mappings (version 9; up to version 8 it was one YAML
string), the type description hash and the message count; per file its path, start,
duration and count; compression format and mode, `custom_data` (string -> string) and the
ROS distro. The MCAP *channel* metadata keeps `offered_qos_profiles` as a YAML string (that
did not change in version 9), so a topic carries its profiles as that string
(`uav_corridor.ros.bag_qos.profiles_to_yaml`) and `bag_metadata` turns it into the list.

`ros2 bag info/play` reads a bag directory through `metadata.yaml`; the copy inside each MCAP
file (metadata record "rosbag2", key "serialized_metadata", bare mapping) lets a single file
be opened on its own. `parse_metadata` reads both, version 4 to 9, leniently (a reader
should open what it can); test/bag/rosbag2_jazzy.py checks what we write against rosbag2's
own strict rules.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import yaml

from uav_corridor.bag.errors import BagFormatError

METADATA_VERSION = 9
ROS_DISTRO = "jazzy"
STORAGE_ID = "mcap"
METADATA_FILE = "metadata.yaml"
METADATA_RECORD = "rosbag2"
#: custom_data key of who wrote the bag
RECORDED_BY = "recorded_by"


@dataclass(frozen=True)
class TopicRecord:
    """What the metadata says about one topic (QoS as the channel's YAML string)."""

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


@dataclass(frozen=True)
class BagInfo:
    """The parts of a bag's metadata a reader needs (from metadata.yaml or a file record)."""

    version: int = 0
    storage_identifier: str = ""
    relative_file_paths: tuple[str, ...] = ()
    #: "" (none), "zstd", or another compressor name
    compression_format: str = ""
    #: "" (none), "message" (each message's CDR compressed) or "file" (whole files)
    compression_mode: str = ""
    ros_distro: str = ""
    custom_data: Mapping[str, str] = field(default_factory=dict)


def qos_list(offered_qos_profiles: str) -> list[Any]:
    """The channel's QoS YAML string as the version-9 list ([] when no publisher was seen)."""
    if not offered_qos_profiles.strip():
        return []
    try:
        parsed = yaml.safe_load(offered_qos_profiles)
    except yaml.YAMLError:
        return []
    return parsed if isinstance(parsed, list) else []


def bag_metadata(topics: Sequence[TopicRecord], files: Sequence[FileRecord],
                 custom_data: Mapping[str, str] | None = None) -> dict[str, Any]:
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
                                "offered_qos_profiles": qos_list(t.offered_qos_profiles),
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
        "custom_data": {RECORDED_BY: "uav_corridor",
                        **{str(k): str(v) for k, v in (custom_data or {}).items()}},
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


def _text(node: Any) -> str:
    return "" if node is None else str(node)


def parse_metadata(text: str) -> BagInfo:
    """A metadata text (wrapped or bare) as BagInfo; raises BagFormatError when it is not a
    rosbag2 metadata mapping at all."""
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise BagFormatError(f"unreadable rosbag2 metadata: {exc}") from None
    if isinstance(data, dict) and "rosbag2_bagfile_information" in data:
        data = data["rosbag2_bagfile_information"]
    if not isinstance(data, dict):
        raise BagFormatError("rosbag2 metadata is not a mapping")
    paths = data.get("relative_file_paths") or []
    custom = data.get("custom_data") or {}
    try:
        version = int(data.get("version", 0))
    except (TypeError, ValueError):
        version = 0
    return BagInfo(
        version=version, storage_identifier=_text(data.get("storage_identifier")),
        relative_file_paths=tuple(str(p) for p in paths) if isinstance(paths, list) else (),
        compression_format=_text(data.get("compression_format")).lower(),
        compression_mode=_text(data.get("compression_mode")).lower().replace("none", ""),
        ros_distro=_text(data.get("ros_distro")),
        custom_data={str(k): _text(v) for k, v in custom.items()}
        if isinstance(custom, dict) else {})


def read_metadata_file(directory: Path) -> BagInfo:
    """A bag directory's metadata.yaml; raises BagFormatError when unreadable."""
    path = directory / METADATA_FILE
    try:
        info = parse_metadata(path.read_text())
    except OSError as exc:
        raise BagFormatError(f"cannot read {path}: {exc.strerror}") from None
    except BagFormatError as exc:
        raise BagFormatError(f"cannot read {path}: {exc}") from None
    if not info.relative_file_paths:
        raise BagFormatError(f"{path}: relative_file_paths is not a list of paths")
    return info


def read_file_list(directory: Path) -> list[str]:
    """Relative paths of a bag directory's files, from metadata.yaml; raises BagFormatError."""
    return list(read_metadata_file(directory).relative_file_paths)


def metadata_from_record(data: Mapping[str, str]) -> BagInfo:
    """What a file's `rosbag2` metadata record says (an empty BagInfo when it says nothing),
    with the record's own ROS_DISTRO key (older writers) as the distro when the text has
    none."""
    text = data.get("serialized_metadata", "")
    info = BagInfo()
    if text:
        try:
            info = parse_metadata(text)
        except BagFormatError:
            info = BagInfo()
    distro = info.ros_distro or data.get("ROS_DISTRO", "")
    return replace(info, ros_distro=distro) if distro != info.ros_distro else info
