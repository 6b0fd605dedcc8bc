"""BagWriter: rosbag2 layout, every project type read back equal by us and by mcap-ros2."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from uav_corridor.bag import definitions
from uav_corridor.bag.errors import BagConfigError, BagWriteError
from uav_corridor.bag.reader import BagReader
from uav_corridor.bag.writer import BagWriter, WriterOptions, header_stamp_ns
from uav_corridor.ros import qos
from uav_corridor.tools.samples.messages import pose_message

from .conftest import T0_NS


def plain(value: Any) -> Any:
    """ROS message / mcap-ros2 decoded object -> nested dicts and lists, for comparison."""
    if hasattr(value, "get_fields_and_field_types"):
        fields = value.get_fields_and_field_types().items()
        # a ROS `byte` (octet) is a 1-byte bytes object in rclpy and an int in mcap-ros2
        return {k: getattr(value, k)[0] if t in ("byte", "octet") else plain(getattr(value, k))
                for k, t in fields}
    if hasattr(value, "__slots__") and not isinstance(value, (bytes, str)):
        return {k: plain(getattr(value, k)) for k in value.__slots__}
    if isinstance(value, (bytes, bytearray)):
        return list(value)
    if isinstance(value, (list, tuple, np.ndarray)) or type(value).__name__ == "array":
        return [plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_every_project_type_reads_back_equal_in_order(sample_bag: Any,
                                                      compression: str) -> None:
    path, written = sample_bag(options=WriterOptions(compression=compression,
                                                     chunk_size_bytes=64 * 1024))
    reader = BagReader(path)
    got = list(reader.read())
    assert [(m.topic, m.time_ns) for m in got] == [(t, ns) for t, _, ns in written]
    assert all(m.message == w for m, (_, w, _) in zip(got, written, strict=True))
    summary = reader.summary()
    assert summary.compression == (compression,)
    assert summary.chunk_count > 1 and not summary.problems and not reader.problems


def test_mcap_reader_validates_crcs_and_mcap_ros2_decodes_the_same_values(
        sample_bag: Any) -> None:
    path, written = sample_bag(options=WriterOptions(chunk_size_bytes=32 * 1024))
    with path.open("rb") as f:
        reader = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        decoded = list(reader.iter_decoded_messages(log_time_order=True))
        summary = reader.get_summary()
    assert header.profile == "ros2"
    assert summary is not None and summary.statistics.message_count == len(written)
    assert len(summary.schemas) == len({definitions.type_name_of(m) for _, m, _ in written})
    for (schema, channel, message, value), (topic, msg, t_ns) in zip(decoded, written,
                                                                     strict=True):
        assert (channel.topic, message.log_time) == (topic, t_ns)
        assert schema.name == definitions.type_name_of(msg) and schema.encoding == "ros2msg"
        assert channel.message_encoding == "cdr"
        assert plain(value) == plain(msg)


def test_publish_time_is_the_header_stamp_and_log_time_the_receive_time(
        sample_bag: Any) -> None:
    path, written = sample_bag(rounds=2)
    raws = list(BagReader(path).messages())
    for raw, (_, msg, t_ns) in zip(raws, written, strict=True):
        assert raw.log_time_ns == t_ns
        if definitions.has_header(type(msg)):
            stamp = msg.header.stamp
            assert raw.publish_time_ns == stamp.sec * 1_000_000_000 + stamp.nanosec
        else:
            assert raw.publish_time_ns == t_ns


@pytest.mark.parametrize(("sec", "nanosec"), [(0, 0), (1_704_067_200, 999_999_999),
                                               (-2, 300_000_000)])
def test_header_stamp_from_cdr(sec: int, nanosec: int) -> None:
    from rclpy.serialization import serialize_message

    msg = pose_message(1, 0)
    msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
    assert header_stamp_ns(serialize_message(msg)) == sec * 1_000_000_000 + nanosec
    assert header_stamp_ns(b"\x00\x01") is None


def test_channel_metadata_holds_qos_and_type_hash(tmp_path: Path) -> None:
    from uav_corridor.ros.bag_qos import profiles_to_yaml

    path = tmp_path / "q.mcap"
    with BagWriter(path) as writer:
        writer.add_topic("/mocap/uav/pose", "geometry_msgs/PoseStamped",
                         profiles_to_yaml([qos.MOCAP]))
        writer.write_message("/mocap/uav/pose", pose_message(0, T0_NS), T0_NS)
    (channel,) = BagReader(path).summary().topics
    assert channel.type_name == "geometry_msgs/msg/PoseStamped"
    assert yaml.safe_load(channel.offered_qos_profiles)[0]["reliability"] == "best_effort"
    with path.open("rb") as f:
        meta = next(iter(make_reader(f).get_summary().channels.values())).metadata
    assert meta["topic_type_hash"] == definitions.type_hash("geometry_msgs/msg/PoseStamped")


def test_split_by_duration_writes_a_rosbag2_directory(sample_bag: Any) -> None:
    path, written = sample_bag("run", rounds=12,
                               options=WriterOptions(max_file_duration_s=0.05))
    files = sorted(path.glob("*.mcap"))
    assert len(files) == 3  # 12 rounds 10 ms apart, a file per 50 ms of log time
    info = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["relative_file_paths"] == ["run_0.mcap", "run_1.mcap", "run_2.mcap"]
    assert info["storage_identifier"] == "mcap" and info["version"] == 9
    assert info["message_count"] == len(written)
    assert sum(f["message_count"] for f in info["files"]) == len(written)
    got = list(BagReader(path).read())
    assert [m.time_ns for m in got] == [t for _, _, t in written]
    for f in files:  # each file stands alone: schemas and channels repeated
        with f.open("rb") as handle:
            summary = make_reader(handle, validate_crcs=True).get_summary()
        assert len(summary.channels) == len({t for t, _, _ in written})


def test_split_by_size(sample_bag: Any) -> None:
    limit = 600_000
    path, written = sample_bag("big", rounds=10, options=WriterOptions(
        max_file_size_bytes=limit, compression="none", chunk_size_bytes=64 * 1024))
    files = list(path.glob("*.mcap"))
    assert len(files) > 1
    assert all(f.stat().st_size < limit + 300_000 for f in files)  # one image over at most
    assert BagReader(path).summary().message_count == len(written)


def test_split_needs_a_directory(tmp_path: Path) -> None:
    with pytest.raises(BagConfigError, match="cannot split into a single file"):
        BagWriter(tmp_path / "x.mcap", WriterOptions(max_file_size_bytes=10_000))


def test_existing_output_is_not_overwritten(tmp_path: Path) -> None:
    (tmp_path / "x.mcap").write_bytes(b"keep")
    with pytest.raises(BagWriteError, match="already exists"):
        BagWriter(tmp_path / "x.mcap")
    (tmp_path / "d").mkdir()
    (tmp_path / "d" / "f").write_text("keep")
    with pytest.raises(BagWriteError, match="already exists"):
        BagWriter(tmp_path / "d")


@pytest.mark.parametrize("options", [{"compression": "gzip"}, {"chunk_size_bytes": 10},
                                     {"max_file_size_bytes": -1}, {"max_chunk_age_s": 0}])
def test_bad_options(options: dict[str, Any]) -> None:
    with pytest.raises(BagConfigError):
        WriterOptions(**options)


def test_topic_type_conflicts_and_unknown_topics(tmp_path: Path) -> None:
    with BagWriter(tmp_path / "t.mcap") as writer:
        writer.add_topic("/a", "std_msgs/msg/String")
        writer.add_topic("/a", "std_msgs/String")  # same type: fine
        with pytest.raises(BagWriteError, match="already recorded as std_msgs/msg/String"):
            writer.add_topic("/a", "geometry_msgs/msg/PoseStamped")
        with pytest.raises(BagWriteError, match="was not added"):
            writer.write("/b", b"\x00\x01\x00\x00", T0_NS)
    with pytest.raises(BagWriteError, match="closed"):
        writer.write("/a", b"\x00\x01\x00\x00", T0_NS)


def test_stale_chunk_is_written_out(tmp_path: Path) -> None:
    path = tmp_path / "s.mcap"
    writer = BagWriter(path, WriterOptions(max_chunk_age_s=0.01))
    writer.write_message("/mocap/uav/pose", pose_message(0, T0_NS), T0_NS)
    size_before = path.stat().st_size
    import time

    time.sleep(0.02)
    assert writer.flush_stale()
    assert path.stat().st_size > size_before  # the chunk is in the file, not in memory
    assert not writer.flush_stale()  # nothing pending any more
    writer.close()
