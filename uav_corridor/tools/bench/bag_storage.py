"""`uav-corridor bench bag --part storage`: this project's MCAP layer against `rosbags`.

The question (issue 18): should `rosbags` replace the hand-written MCAP reading (bag/reader,
mcap_scan, metadata, definitions)? Measured on the same one-minute bag of 30 Hz 320x240
camera frames (with sensor noise), camera_info and 100 Hz poses, CDR serialized once
beforehand so that only the storage is timed:

- write: BagWriter (mcap library, zstd chunks, crash-safe unbuffered file) against rosbags'
  Writer (mcap storage with zstd chunks, and sqlite3);
- read: every raw message, BagReader against rosbags' Reader, on each file;
- recovery: the MCAP files cut as a recorder killed mid-write leaves them (in the middle of a
  chunk, and after the last complete chunk, without summary and footer): messages each
  reader still returns.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

IMAGE_TOPIC, INFO_TOPIC, POSE_TOPIC = "/camera/image_raw", "/camera/camera_info", \
    "/mocap/uav/pose"

Events = list[tuple[str, str, int, bytes]]  # topic, type, log ns, CDR


def _events(seconds: float, frames: list[np.ndarray], info: Any,
            image: Callable[[np.ndarray, int], Any]) -> Events:
    from rclpy.serialization import serialize_message

    from uav_corridor.tools.samples.messages import pose_message, stamp

    t0 = 1_704_067_200_000_000_000
    out: Events = []
    timeline = sorted([(round(k * 1e9 / 30), 0, k) for k in range(round(seconds * 30))]
                      + [(j * 10_000_000, 1, j) for j in range(round(seconds * 100))])
    for offset_ns, kind, index in timeline:
        t_ns = t0 + offset_ns
        if kind == 1:
            out.append((POSE_TOPIC, "geometry_msgs/msg/PoseStamped", t_ns,
                        serialize_message(pose_message(index, t_ns))))
            continue
        info.header.stamp = stamp(t_ns)
        out.append((INFO_TOPIC, "sensor_msgs/msg/CameraInfo", t_ns, serialize_message(info)))
        out.append((IMAGE_TOPIC, "sensor_msgs/msg/Image", t_ns,
                    serialize_message(image(frames[index % len(frames)], t_ns))))
    return out


def _write_ours(path: Path, events: Events) -> None:
    from uav_corridor.bag.writer import BagWriter

    with BagWriter(path) as writer:
        for topic, type_name, t_ns, data in events:
            writer.add_topic(topic, type_name)
            writer.write(topic, data, t_ns)


def _write_rosbags(path: Path, events: Events, storage: str) -> Path:
    from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    writer = Writer(path, version=9, storage_plugin=plugin)
    if storage == "mcap":  # chunk compression, as ours (rosbag2's mcap "zstd" preset)
        writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    with writer:
        connections: dict[str, Any] = {}
        for topic, type_name, t_ns, data in events:
            if topic not in connections:
                connections[topic] = writer.add_connection(topic, type_name, typestore=store)
            writer.write(connections[topic], t_ns, data)
    return next(p for p in path.iterdir() if p.suffix in (".mcap", ".db3"))


def _read_ours(path: Path) -> int:
    from uav_corridor.bag.reader import BagReader

    return sum(1 for _ in BagReader(path).messages())


def _read_rosbags(path: Path) -> int:
    from rosbags.rosbag2 import Reader

    with Reader(path) as reader:
        return sum(1 for _ in reader.messages())


def _timed(action: Callable[[], Any]) -> tuple[float, Any]:
    start = time.perf_counter()
    result = action()
    return time.perf_counter() - start, result


def _recovered(read: Callable[[Path], int], path: Path) -> str:
    try:
        return str(read(path))
    except Exception as exc:  # what each library raises on a damaged file
        return f"0 ({type(exc).__name__}: {str(exc)[:60]})"


def _cuts(path: Path, out_dir: Path) -> dict[str, Path]:
    """The file cut in the middle of its middle chunk, and after its last complete chunk
    (with its message indexes): what a hard kill leaves."""
    from mcap.reader import make_reader

    with path.open("rb") as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    data = path.read_bytes()
    mid = chunks[len(chunks) // 2]
    last = chunks[-2]
    cuts = {"cut mid-chunk": mid.chunk_start_offset + mid.chunk_length // 2,
            "killed between chunks": last.chunk_start_offset + last.chunk_length
            + last.message_index_length}
    out = {}
    for name, size in cuts.items():
        target = out_dir / f"{path.stem}-{name.replace(' ', '_')}.mcap"
        target.write_bytes(data[:size])
        out[name] = target
    return out


def compare(tmp: Path, seconds: float, frames: list[np.ndarray], info: Any,
            image: Callable[[np.ndarray, int], Any]) -> None:
    events = _events(seconds, frames, info, image)
    megabytes = sum(len(e[3]) for e in events) / 1e6
    print(f"S. storage: {len(events)} messages, {megabytes:.0f} MB of CDR ({seconds:.0f} s "
          f"of 30 Hz images, camera_info, 100 Hz poses)")
    ours = tmp / "ours.mcap"
    files: dict[str, Path] = {}
    t, _ = _timed(lambda: _write_ours(ours, events))
    files["BagWriter mcap (zstd chunks)"] = ours
    print(f"   write  BagWriter mcap zstd      {t:6.2f} s  {megabytes / t:6.1f} MB/s  "
          f"{seconds / t:5.1f}x real time  {ours.stat().st_size / 1e6:6.1f} MB")
    for storage in ("mcap", "sqlite3"):
        t, path = _timed(lambda s=storage: _write_rosbags(tmp / f"rosbags_{s}", events, s))
        files[f"rosbags {storage}"] = path
        print(f"   write  rosbags {storage:<15} {t:6.2f} s  {megabytes / t:6.1f} MB/s  "
              f"{seconds / t:5.1f}x real time  {path.stat().st_size / 1e6:6.1f} MB")
    for label, path in files.items():
        for reader_name, read in (("BagReader", _read_ours), ("rosbags", _read_rosbags)):
            t, n = _timed(lambda r=read, p=path: r(p))
            print(f"   read   {reader_name:<9} <- {label:<29} {t:6.2f} s  "
                  f"{megabytes / t:6.1f} MB/s  {n} messages")
    for label in ("BagWriter mcap (zstd chunks)", "rosbags mcap"):
        for cut, path in _cuts(files[label], tmp).items():
            print(f"   recover {label} {cut}: BagReader {_recovered(_read_ours, path)}, "
                  f"rosbags {_recovered(_read_rosbags, path)} messages")
