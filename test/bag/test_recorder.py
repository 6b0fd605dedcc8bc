"""Recorder core: topic selection and the writer thread (no ROS)."""

from __future__ import annotations

from pathlib import Path

import pytest
from rclpy.serialization import serialize_message

from uav_corridor.bag.errors import BagConfigError, BagWriteError, UnknownMessageTypeError
from uav_corridor.bag.reader import BagReader
from uav_corridor.bag.recorder import Recorder, TopicSelection, is_hidden
from uav_corridor.bag.writer import WriterOptions
from uav_corridor.tools.samples.messages import image_message, pose_message

from .conftest import T0_NS


@pytest.mark.parametrize(("selection", "topic", "expected"), [
    (TopicSelection(topics=("/a",)), "/a", True),
    (TopicSelection(topics=("/a",)), "/b", False),
    (TopicSelection(all_topics=True), "/anything/at/all", True),
    (TopicSelection(all_topics=True), "/robot/_action/status", False),
    (TopicSelection(all_topics=True, include_hidden=True), "/robot/_action/status", True),
    (TopicSelection(topics=("/_hidden",)), "/_hidden", True),
    (TopicSelection(regex="^/camera/"), "/camera/image_raw", True),
    (TopicSelection(regex="^/camera/"), "/sim/camera/image_raw", False),
    (TopicSelection(regex="pose"), "/mocap/uav/pose", True),
    (TopicSelection(all_topics=True, exclude_regex="image"), "/camera/image_raw", False),
    (TopicSelection(topics=("/camera/image_raw",), exclude_regex="image"),
     "/camera/image_raw", True),
    (TopicSelection(), "/a", False),
])
def test_topic_selection(selection: TopicSelection, topic: str, expected: bool) -> None:
    assert selection.matches(topic) is expected


def test_bad_regex() -> None:
    with pytest.raises(BagConfigError, match="regex '\\(' is not a valid regex"):
        TopicSelection(regex="(")
    with pytest.raises(BagConfigError, match="exclude_regex"):
        TopicSelection(all_topics=True, exclude_regex="[")


@pytest.mark.parametrize(("topic", "hidden"), [("/a/b", False), ("/_a", True),
                                               ("/a/_b/c", True), ("/a_b", False)])
def test_is_hidden(topic: str, hidden: bool) -> None:
    assert is_hidden(topic) is hidden


def test_recorder_writes_stamps_and_finishes(tmp_path: Path) -> None:
    recorder = Recorder(tmp_path / "r.mcap", TopicSelection(all_topics=True))
    recorder.add_topic("/pose", "geometry_msgs/msg/PoseStamped")
    recorder.add_topic("/image", "sensor_msgs/msg/Image")
    assert not recorder.wants("/pose") and recorder.wants("/other")
    for i in range(20):
        assert recorder.record("/pose", serialize_message(pose_message(i, T0_NS + i)),
                               T0_NS + 5_000 + i)
        assert recorder.record("/image", serialize_message(image_message(i, T0_NS + i)),
                               T0_NS + 6_000 + i)
    stats = recorder.close()
    assert (stats.received, stats.written, stats.dropped, stats.queued_bytes) == (40, 40, 0, 0)
    raws = list(BagReader(tmp_path / "r.mcap").messages())
    assert len(raws) == 40
    assert all(r.publish_time_ns == T0_NS + (r.log_time_ns - T0_NS) % 1000 for r in raws)
    assert recorder.close() == stats  # idempotent


def test_full_queue_drops_and_counts(tmp_path: Path) -> None:
    recorder = Recorder(tmp_path / "q.mcap", TopicSelection(all_topics=True),
                        max_queue_bytes=1000)
    recorder.add_topic("/image", "sensor_msgs/msg/Image")
    data = serialize_message(image_message(0, T0_NS))  # 230 kB > 1000 bytes of queue
    assert not recorder.record("/image", data, T0_NS)
    stats = recorder.close()
    assert (stats.received, stats.dropped, stats.written) == (1, 1, 0)


def test_nothing_recorded_leaves_no_bag(tmp_path: Path) -> None:
    recorder = Recorder(tmp_path / "never", TopicSelection(topics=("/a",)))
    assert recorder.close().files == ()
    assert not (tmp_path / "never").exists()


def test_recorder_errors(tmp_path: Path) -> None:
    (tmp_path / "taken.mcap").write_bytes(b"x")
    with pytest.raises(BagWriteError, match="already exists"):
        Recorder(tmp_path / "taken.mcap", TopicSelection(all_topics=True))
    recorder = Recorder(tmp_path / "e", TopicSelection(all_topics=True),
                        WriterOptions(max_file_size_bytes=1 << 20))
    with pytest.raises(UnknownMessageTypeError, match="lab_msgs/msg/Nope' is not installed"):
        recorder.add_topic("/x", "lab_msgs/msg/Nope")
    with pytest.raises(BagWriteError, match="was not added"):
        recorder.record("/x", b"\x00\x01\x00\x00", T0_NS)
    recorder.close()
