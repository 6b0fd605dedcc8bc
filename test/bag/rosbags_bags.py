"""Bags written by `rosbags`, the way other labs' tools write them: rosbag2 mcap and sqlite3
storage, metadata version 8 or 9, rosbag2's message (zstd; lz4 as other compressor plugins
write it) and file compression."""

from __future__ import annotations

import types
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import lz4.frame
import pytest
import rosbags.rosbag2.writer as rosbags_writer
from rclpy.serialization import serialize_message
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore
from std_msgs.msg import String

from uav_corridor.bag import definitions
from uav_corridor.tools.samples.messages import camera_info_message, image_message, pose_message

T0_NS = 1_704_067_200_000_000_000
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
BEST_EFFORT = Qos(QosHistory.KEEP_LAST, 10, QosReliability.BEST_EFFORT, QosDurability.VOLATILE,
                  QosTime(0, 0), QosTime(0, 0), QosLiveliness.AUTOMATIC, QosTime(0, 0), False)


@dataclass(frozen=True)
class Kind:
    """How a bag is written."""

    storage: str  # "mcap" | "sqlite3"
    version: int  # 8 | 9
    compression: str = ""  # "" | "message" | "file"
    compressor: str = "zstd"  # "zstd" | "lz4" (message mode only)

    @property
    def id(self) -> str:
        comp = f"-{self.compressor}-per-{self.compression}" if self.compression else ""
        return f"{self.storage}-v{self.version}{comp}"

    @property
    def suffix(self) -> str:
        return ".mcap" if self.storage == "mcap" else ".db3"


KINDS = [Kind("mcap", 8), Kind("mcap", 9), Kind("mcap", 9, "message"),
         Kind("mcap", 9, "message", "lz4"), Kind("mcap", 9, "file"), Kind("sqlite3", 8),
         Kind("sqlite3", 9), Kind("sqlite3", 9, "message"), Kind("sqlite3", 9, "message", "lz4"),
         Kind("sqlite3", 9, "file")]
KIND_PARAMS = [pytest.param(k, id=k.id) for k in KINDS]


def messages() -> list[tuple[str, Any, int]]:
    """(topic, rclpy message, log ns): 100 Hz poses, 10 Hz images and camera info, and two
    latched strings, in log-time order."""
    out: list[tuple[str, Any, int]] = []
    for i in range(50):
        t_ns = T0_NS + i * 10_000_000
        out.append(("/mocap/uav/pose", pose_message(i, t_ns), t_ns + 1000))
        if i % 10 == 0:
            out.append(("/camera/image_raw", image_message(i, t_ns), t_ns + 2000))
            out.append(("/camera/camera_info", camera_info_message(t_ns), t_ns + 3000))
        if i in (0, 30):
            out.append(("/mission/phase", String(data=f"phase {i}"), t_ns + 4000))
    return out


def write_with_rosbags(directory: Path, kind: Kind, monkeypatch: pytest.MonkeyPatch
                       ) -> list[tuple[str, Any, int]]:
    """Write `messages()` into the bag directory `directory`; returns what was written."""
    plugin = StoragePlugin.MCAP if kind.storage == "mcap" else StoragePlugin.SQLITE3
    writer = Writer(directory, version=kind.version, storage_plugin=plugin)  # type: ignore[arg-type]
    if kind.compression:
        writer.set_compression(CompressionMode[kind.compression.upper()], CompressionFormat.ZSTD)
    if kind.compressor == "lz4":
        # rosbags compresses with zstd only: give it an lz4 frame compressor, as an lz4
        # compression plugin of rosbag2 would write
        monkeypatch.setattr(rosbags_writer, "zstd",
                            types.SimpleNamespace(compress=lz4.frame.compress))
        writer.compression_format = "lz4"
    written = messages()
    with writer:
        connections = {}
        for topic, msg, _ in written:
            if topic not in connections:
                connections[topic] = writer.add_connection(
                    topic, definitions.type_name_of(msg), typestore=TYPESTORE,
                    offered_qos_profiles=[BEST_EFFORT])
        for topic, msg, t_ns in written:
            writer.write(connections[topic], t_ns, serialize_message(msg))
    return written


def storage_file(directory: Path) -> Path:
    """The one storage file of a rosbags-written directory."""
    (path,) = [p for p in directory.iterdir() if p.name != "metadata.yaml"]
    return path
