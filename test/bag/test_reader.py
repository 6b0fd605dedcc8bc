"""BagReader on damaged input: truncated, garbage appended, bad chunks, unknown schemas."""

from __future__ import annotations

import logging
import shutil
from pathlib import Path
from typing import Any

import pytest
from mcap.reader import make_reader

from uav_corridor.bag.errors import BagFormatError
from uav_corridor.bag.reader import BagDamagedError, BagReader, read_messages
from uav_corridor.bag.writer import WriterOptions
from uav_corridor.tools.samples.messages import write_foreign_bag

from .conftest import T0_NS

SMALL_CHUNKS = WriterOptions(chunk_size_bytes=64 * 1024)


def _chunks(path: Path) -> list[Any]:
    with path.open("rb") as f:
        return make_reader(f).get_summary().chunk_indexes


@pytest.mark.parametrize("which", [1, 3])
def test_file_cut_mid_chunk_keeps_every_complete_chunk(sample_bag: Any, tmp_path: Path,
                                                       which: int) -> None:
    path, written = sample_bag(rounds=8, options=SMALL_CHUNKS)
    chunks = _chunks(path)
    cut = chunks[which].chunk_start_offset + chunks[which].chunk_length // 2
    damaged = tmp_path / "cut.mcap"
    damaged.write_bytes(path.read_bytes()[:cut])
    expected = [(t, ns) for t, _, ns in written if ns <= chunks[which - 1].message_end_time]

    reader = BagReader(damaged)
    summary = reader.summary()
    assert summary.message_count == len(expected)
    assert len(summary.problems) == 1
    assert "truncated" in summary.problems[0] and f"byte {chunks[which].chunk_start_offset}" \
        in summary.problems[0]
    got = [(m.topic, m.time_ns) for m in reader.read()]
    assert got == expected
    assert reader.problems == list(summary.problems)


def test_recorder_killed_between_chunks_loses_only_the_open_chunk(sample_bag: Any,
                                                                  tmp_path: Path) -> None:
    """A file without summary and footer (what SIGKILL leaves) is read to its last chunk."""
    path, written = sample_bag(rounds=8, options=SMALL_CHUNKS)
    chunks = _chunks(path)
    last = chunks[-2]
    end = last.chunk_start_offset + last.chunk_length + last.message_index_length
    damaged = tmp_path / "killed.mcap"
    damaged.write_bytes(path.read_bytes()[:end])
    summary = BagReader(damaged).summary()
    assert summary.message_count == sum(1 for *_, ns in written if ns <= last.message_end_time)
    assert "without its summary and footer" in summary.problems[0]


def test_garbage_appended_is_reported_and_everything_recovered(sample_bag: Any,
                                                               tmp_path: Path) -> None:
    path, written = sample_bag(rounds=4)
    damaged = tmp_path / "garbage.mcap"
    damaged.write_bytes(path.read_bytes() + b"\x07garbage that is not MCAP" * 10)
    reader = BagReader(damaged)
    summary = reader.summary()
    assert summary.message_count == len(written)
    (problem,) = summary.problems
    assert "250 bytes of unexpected data after the end" in problem
    assert len(list(reader.read())) == len(written)


def test_chunk_with_bad_crc_is_skipped_and_reading_goes_on(sample_bag: Any,
                                                           tmp_path: Path) -> None:
    path, written = sample_bag(rounds=8, options=WriterOptions(chunk_size_bytes=64 * 1024,
                                                               compression="none"))
    chunks = _chunks(path)
    bad = chunks[2]
    data = bytearray(path.read_bytes())
    data[bad.chunk_start_offset + bad.chunk_length - 100] ^= 0xFF  # flip a payload byte
    damaged = tmp_path / "crc.mcap"
    damaged.write_bytes(bytes(data))
    reader = BagReader(damaged)
    got = [m.time_ns for m in reader.read()]
    lost = {ns for *_, ns in written if bad.message_start_time <= ns <= bad.message_end_time}
    assert got == [ns for *_, ns in written if ns not in lost]
    assert any(f"chunk at byte {bad.chunk_start_offset} is damaged" in p
               for p in reader.problems)


def test_unknown_schema_is_skipped_with_a_warning(tmp_path: Path,
                                                  caplog: pytest.LogCaptureFixture) -> None:
    path = tmp_path / "unknown.mcap"
    write_foreign_bag(path, rounds=3)
    reader = BagReader(path)
    with caplog.at_level(logging.WARNING, logger="uav_corridor.bag.reader"):
        got = list(reader.read())
    assert [m.topic for m in got] == ["/pose"] * 3
    assert len(reader.warnings) == 2  # one warning per skipped topic, not per message
    assert any("lab_msgs/msg/Thing" in w and "not installed" in w for w in reader.warnings)
    assert any("'/proto'" in w and "protobuf" in w for w in reader.warnings)
    assert sum("skipping topic" in r.message for r in caplog.records) == 2
    assert not reader.problems  # a skipped type is not damage
    assert len(reader.summary().topics) == 3  # info still lists them


def test_read_messages_api_and_start_offset(sample_bag: Any) -> None:
    path, written = sample_bag(rounds=6, topics={"/mocap/uav/pose", "/camera/image_raw"})
    got = list(read_messages(path, topics=["/mocap/uav/pose"], start_offset_s=0.025))
    expected = [(t, m, ns) for t, m, ns in written
                if t == "/mocap/uav/pose" and ns >= T0_NS + 25_000_000]
    assert [tuple(g) for g in got] == expected
    topic, message, time_ns = got[0]
    assert (topic, time_ns) == expected[0][::2] and message == expected[0][1]


def test_strict_read_raises_after_yielding_what_was_recovered(sample_bag: Any,
                                                              tmp_path: Path) -> None:
    path, written = sample_bag(rounds=4)
    damaged = tmp_path / "g.mcap"
    damaged.write_bytes(path.read_bytes() + b"junk")
    got = []
    with pytest.raises(BagDamagedError, match="unexpected data after the end"):
        got.extend(read_messages(damaged, strict=True))
    assert len(got) == len(written)


@pytest.mark.parametrize("content", [b"", b"not an mcap file at all", b"\x89MCAP0\r"])
def test_not_an_mcap_file(tmp_path: Path, content: bytes) -> None:
    path = tmp_path / "x.mcap"
    path.write_bytes(content)
    with pytest.raises(BagFormatError, match="not an MCAP file"):
        BagReader(path)


def test_missing_and_empty_bags(tmp_path: Path) -> None:
    with pytest.raises(BagFormatError, match="no bag at"):
        BagReader(tmp_path / "nothing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(BagFormatError, match=r"holds no \.mcap or \.db3 files"):
        BagReader(tmp_path / "empty")


def test_directory_without_metadata_reads_files_by_index(sample_bag: Any,
                                                         tmp_path: Path) -> None:
    path, written = sample_bag("split", rounds=12,
                               options=WriterOptions(max_file_duration_s=0.03))
    copy = tmp_path / "copy"
    shutil.copytree(path, copy)
    (copy / "metadata.yaml").unlink()
    assert len(list(copy.glob("*.mcap"))) >= 4  # _10 must sort after _2
    assert [m.time_ns for m in BagReader(copy).read()] == [ns for *_, ns in written]


def test_metadata_listing_a_missing_file(sample_bag: Any) -> None:
    path, _ = sample_bag("split2", rounds=6, options=WriterOptions(max_file_duration_s=0.02))
    (path / "split2_1.mcap").unlink()
    with pytest.raises(BagFormatError, match="lists missing files"):
        BagReader(path)


def test_unchunked_file_from_another_writer_is_summarised_by_scanning(tmp_path: Path) -> None:
    """rosbag2's `fastwrite` preset writes no chunks (and so no message indexes)."""
    from mcap.writer import Writer as McapWriter
    from rclpy.serialization import serialize_message

    from uav_corridor.bag.definitions import message_definition
    from uav_corridor.tools.samples.messages import pose_message

    path = tmp_path / "flat.mcap"
    with path.open("wb") as f:
        writer = McapWriter(f, use_chunking=False)
        writer.start(profile="ros2", library="fastwrite")
        schema = writer.register_schema("geometry_msgs/msg/PoseStamped", "ros2msg",
                                        message_definition("geometry_msgs/msg/PoseStamped")
                                        .encode())
        channel = writer.register_channel("/pose", "cdr", schema)
        for i in range(5):
            writer.add_message(channel, T0_NS + i * 1000, serialize_message(
                pose_message(i, T0_NS)), T0_NS + i * 1000)
        writer.finish()
    summary = BagReader(path).summary()
    assert not summary.problems and summary.chunk_count == 0
    assert (summary.start_ns, summary.end_ns, summary.message_count) == (
        T0_NS, T0_NS + 4000, 5)
    assert len(list(BagReader(path).read())) == 5
