"""Reading a bag with `rosbags` (an independent, pure-Python rosbag2 implementation) and
comparing it, message by message and field by field, with what BagReader reads."""

from __future__ import annotations

import dataclasses
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore

from uav_corridor.bag import definitions
from uav_corridor.bag.errors import UnknownMessageTypeError
from uav_corridor.bag.reader import BagReader

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


def _installed(type_name: str) -> bool:
    try:
        definitions.message_class(type_name)
    except UnknownMessageTypeError:
        return False
    return True


def plain(value: Any) -> Any:
    """An rclpy or rosbags message as nested dicts/lists of plain values."""
    if hasattr(value, "get_fields_and_field_types"):  # rclpy
        # a `byte` is a 1-byte bytes object in rclpy and an int in rosbags
        return {k: getattr(value, k)[0] if t in ("byte", "octet") else plain(getattr(value, k))
                for k, t in value.get_fields_and_field_types().items()}
    if dataclasses.is_dataclass(value):  # rosbags (constants are ClassVars, not fields)
        return {f.name: plain(getattr(value, f.name)) for f in dataclasses.fields(value)
                if f.name != "__msgtype__" and not f.name.isupper()}  # constants: ClassVar-less
    if isinstance(value, (bytes, bytearray)):
        return bytes(value)
    if isinstance(value, np.ndarray) or type(value).__name__ == "array":
        return np.asarray(value).tobytes()  # primitive arrays: compare the bytes
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def read_with_rosbags(path: Path) -> list[tuple[str, int, Any]]:
    """(topic, log time ns, rosbags-decoded message) of every message, in log-time order."""
    out = []
    with Reader(path) as reader:
        for connection, t_ns, data in reader.messages():
            out.append((connection.topic, t_ns,
                        TYPESTORE.deserialize_cdr(data, connection.msgtype)))
    return out


def assert_rosbags_reads_what_bag_reader_reads(path: Path, compare_values: bool = True
                                                ) -> int:
    """rosbags opens the bag, finds the same topics, types and counts, and (with
    `compare_values`) decodes every message to the same values; returns the count."""
    reader = BagReader(path)
    summary = reader.summary()
    assert not summary.problems, summary.problems
    with Reader(path) as bag:
        types = {c.topic: c.msgtype for c in bag.connections}
        counts = Counter(c.topic for c, _, _ in bag.messages())
    assert types == {t.name: t.type_name for t in summary.topics}
    assert dict(counts) == {t.name: t.message_count for t in summary.topics if t.message_count}
    if compare_values:
        ours = sorted(((m.topic, m.time_ns, m.message) for m in reader.read()),
                      key=lambda m: (m[1], m[0]))
        theirs = sorted(read_with_rosbags(path), key=lambda m: (m[1], m[0]))
        assert len(theirs) == summary.message_count
        # rclpy has no class for a type that is not installed (tf2_msgs/TFMessage of the
        # camera mount): rosbags decodes those, BagReader skips them with a warning
        skipped = {t.name for t in summary.topics if not _installed(t.type_name)}
        assert all(f"skipping topic '{t}'" in " ".join(reader.warnings) for t in skipped
                   if types[t] in TYPESTORE.types)
        theirs = [m for m in theirs if m[0] not in skipped]
        assert len(ours) == len(theirs)
        for (topic, t_ns, msg), (topic2, t2_ns, msg2) in zip(ours, theirs, strict=True):
            assert (topic, t_ns) == (topic2, t2_ns)
            assert plain(msg) == plain(msg2), topic
    return summary.message_count
