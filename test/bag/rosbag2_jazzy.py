"""rosbag2 Jazzy's metadata decoder, ported from its C++ (jazzy branch of ros2/rosbag2) to
check what the project writes the way `ros2 bag info/play` would read it.

Sources, decode paths only:
- rosbag2_storage/include/rosbag2_storage/yaml.hpp: convert<BagMetadata>, <TopicInformation>,
  <TopicMetadata>, <FileInformation>, durations and time points, custom_data;
- rosbag2_storage/src/rosbag2_storage/qos.cpp: convert<rclcpp::QoS>::decode (integer
  policies mean version 8, names version 9), convert<rmw_time_t>::decode, the vector decode
  that requires a YAML sequence (`decode_for_version` throws TypedBadConversion otherwise);
- rosbag2_storage_mcap/src/mcap_storage.cpp read_metadata(): a file's "rosbag2" metadata
  record, key serialized_metadata, a bare mapping decoded with convert<BagMetadata>;
- rmw/src/qos_string_conversions.c (jazzy): the exact, case-sensitive policy names.

The YAML is loaded with PyYAML's BaseLoader, which keeps every scalar a string like
yaml-cpp does; each `.as<T>()` of the C++ is one conversion below that raises where
yaml-cpp throws (a missing key, a map where a scalar is expected, a non-number...).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

import yaml


class Rosbag2DecodeError(Exception):
    """Where rosbag2 Jazzy would throw (YAML::BadConversion / InvalidNode)."""


_INT = re.compile(r"^[-+]?(0x[0-9a-fA-F]+|0o?[0-7]+|[0-9]+)$")
_TRUE = {"y", "Y", "yes", "Yes", "YES", "true", "True", "TRUE", "on", "On", "ON"}
_FALSE = {"n", "N", "no", "No", "NO", "false", "False", "FALSE", "off", "Off", "OFF"}
# rmw's *_from_str (exact strings); anything else is the policy's UNKNOWN value
HISTORY = {"system_default": 0, "keep_last": 1, "keep_all": 2}
RELIABILITY = {"system_default": 0, "reliable": 1, "best_effort": 2, "best_available": 4}
DURABILITY = {"system_default": 0, "transient_local": 1, "volatile": 2, "best_available": 4}
LIVELINESS = {"system_default": 0, "automatic": 1, "manual_by_topic": 3, "best_available": 5}
UNKNOWN = {"history": 3, "reliability": 3, "durability": 3, "liveliness": 4}
KEEP_LAST = 1


def _get(node: Any, key: str) -> Any:
    if not isinstance(node, dict) or key not in node:
        raise Rosbag2DecodeError(f"invalid node: no key '{key}'")
    return node[key]


def as_str(node: Any) -> str:
    if not isinstance(node, str):
        raise Rosbag2DecodeError(f"bad conversion to std::string: {node!r}")
    return node


def as_int(node: Any, unsigned: bool = False) -> int:
    text = as_str(node)
    if not _INT.match(text) or (unsigned and text.startswith("-")):
        raise Rosbag2DecodeError(f"bad conversion to integer: {text!r}")
    return int(text, 0) if text.lstrip("+-").startswith("0x") else int(text)


def as_bool(node: Any) -> bool:
    text = as_str(node)
    if text in _TRUE:
        return True
    if text in _FALSE:
        return False
    raise Rosbag2DecodeError(f"bad conversion to bool: {text!r}")


def as_seq(node: Any) -> list[Any]:
    if not isinstance(node, list):
        raise Rosbag2DecodeError(f"bad conversion: not a sequence: {node!r}")
    return node


@dataclass(frozen=True)
class Qos:
    history: int
    depth: int
    reliability: int
    durability: int
    deadline_ns: int
    lifespan_ns: int
    liveliness: int
    liveliness_lease_duration_ns: int
    avoid_ros_namespace_conventions: bool


_FOXY_INFINITE = {(0x7FFFFFFF, 0xFFFFFFFF), (0x7FFFFFFF, 0x7FFFFFFF),
                  divmod(0x7FFFFFFFFFFFFFFF, 1_000_000_000)}


def decode_rmw_time(node: Any) -> int:
    sec, nsec = as_int(_get(node, "sec"), True), as_int(_get(node, "nsec"), True)
    if (sec, nsec) in _FOXY_INFINITE:
        return 0x7FFFFFFFFFFFFFFF
    return sec * 1_000_000_000 + nsec


def decode_qos(node: Any) -> Qos:
    """convert<rclcpp::QoS>::decode: the format is auto-detected from `history`."""
    raw_history = _get(node, "history")
    try:
        history = as_int(raw_history)
        v8 = 0 <= history <= 3
    except Rosbag2DecodeError:
        v8 = False
    if v8:
        reliability = as_int(_get(node, "reliability"))
        durability = as_int(_get(node, "durability"))
        liveliness = as_int(_get(node, "liveliness"))
    else:
        history = HISTORY.get(as_str(raw_history), UNKNOWN["history"])
        reliability = RELIABILITY.get(as_str(_get(node, "reliability")), UNKNOWN["reliability"])
        durability = DURABILITY.get(as_str(_get(node, "durability")), UNKNOWN["durability"])
        liveliness = LIVELINESS.get(as_str(_get(node, "liveliness")), UNKNOWN["liveliness"])
    depth = as_int(_get(node, "depth")) if history == KEEP_LAST else 0
    return Qos(history, depth, reliability, durability,
               decode_rmw_time(_get(node, "deadline")), decode_rmw_time(_get(node, "lifespan")),
               liveliness, decode_rmw_time(_get(node, "liveliness_lease_duration")),
               as_bool(_get(node, "avoid_ros_namespace_conventions")))


def qos_vector_from_string(text: str, version: int) -> list[Qos]:
    """rosbag2_storage::to_rclcpp_qos_vector: the channel metadata's string form."""
    if not text:
        return []
    return [decode_qos(n) for n in as_seq(yaml.load(text, Loader=yaml.BaseLoader))]


@dataclass(frozen=True)
class Topic:
    name: str
    type: str
    serialization_format: str
    offered_qos_profiles: list[Qos]
    type_description_hash: str
    message_count: int


@dataclass(frozen=True)
class BagMetadata:
    version: int
    storage_identifier: str
    duration_ns: int
    starting_time_ns: int
    message_count: int
    topics: list[Topic]
    relative_file_paths: list[str]
    compression_format: str
    compression_mode: str
    files: list[dict[str, Any]]
    custom_data: dict[str, str]
    ros_distro: str


def _decode_topic(node: Any, version: int) -> Topic:
    meta = _get(node, "topic_metadata")
    if version >= 9:
        profiles = [decode_qos(n) for n in as_seq(_get(meta, "offered_qos_profiles"))]
    elif version >= 4:
        profiles = qos_vector_from_string(as_str(_get(meta, "offered_qos_profiles")), version)
    else:
        profiles = []
    return Topic(as_str(_get(meta, "name")), as_str(_get(meta, "type")),
                 as_str(_get(meta, "serialization_format")), profiles,
                 as_str(_get(meta, "type_description_hash")) if version >= 7 else "",
                 as_int(_get(node, "message_count"), True))


def _decode_file(node: Any) -> dict[str, Any]:
    return {"path": as_str(_get(node, "path")),
            "starting_time_ns": as_int(_get(_get(node, "starting_time"),
                                            "nanoseconds_since_epoch"), True),
            "duration_ns": as_int(_get(_get(node, "duration"), "nanoseconds"), True),
            "message_count": as_int(_get(node, "message_count"), True)}


def _decode_custom_data(node: Any) -> dict[str, str]:
    raw = _get(node, "custom_data")
    if isinstance(raw, dict):
        return {as_str(k): as_str(v) for k, v in raw.items()}
    if raw in ("", "~", "null", "Null", "NULL"):  # a null node iterates as empty
        return {}
    raise Rosbag2DecodeError(f"custom_data is not a map: {raw!r}")


def decode_bag_metadata(node: Any) -> BagMetadata:
    """convert<rosbag2_storage::BagMetadata>::decode."""
    version = as_int(_get(node, "version"))
    return BagMetadata(  # the fields in the order the C++ decodes them
        version=version, storage_identifier=as_str(_get(node, "storage_identifier")),
        duration_ns=as_int(_get(_get(node, "duration"), "nanoseconds"), True),
        starting_time_ns=as_int(_get(_get(node, "starting_time"), "nanoseconds_since_epoch"),
                                True),
        message_count=as_int(_get(node, "message_count"), True),
        topics=[_decode_topic(t, version)
                for t in as_seq(_get(node, "topics_with_message_count"))],
        relative_file_paths=[as_str(p) for p in as_seq(_get(node, "relative_file_paths"))],
        compression_format=as_str(_get(node, "compression_format")) if version >= 3 else "",
        compression_mode=as_str(_get(node, "compression_mode")) if version >= 3 else "",
        files=[_decode_file(f) for f in as_seq(_get(node, "files"))] if version >= 5 else [],
        custom_data=_decode_custom_data(node) if version >= 6 else {},
        ros_distro=as_str(_get(node, "ros_distro")) if version >= 8 else "")


def read_metadata_yaml(text: str) -> BagMetadata:
    """MetadataIo::read_metadata: metadata.yaml of a bag directory."""
    return decode_bag_metadata(
        _get(yaml.load(text, Loader=yaml.BaseLoader), "rosbag2_bagfile_information"))


def read_mcap_record(serialized_metadata: str) -> BagMetadata:
    """MCAPStorage::read_metadata: the bare mapping of a file's rosbag2 record."""
    return decode_bag_metadata(yaml.load(serialized_metadata, Loader=yaml.BaseLoader))
