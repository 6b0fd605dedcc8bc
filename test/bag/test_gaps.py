"""R9: gaps per topic against its measured rate, drops, and where they are reported."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st
from rclpy.serialization import serialize_message

from uav_corridor.bag.gaps import GapCounter, RecordingHealth, TopicGaps, report_rows
from uav_corridor.bag.info import format_summary
from uav_corridor.bag.reader import BagReader
from uav_corridor.bag.recorder import Recorder, TopicSelection
from uav_corridor.bag.writer import WriterOptions
from uav_corridor.tools.samples.messages import image_message, pose_message

from . import rosbag2_jazzy as jazzy
from .conftest import T0_NS

MS = 1_000_000


def _times(period_ns: int, n: int, gaps: dict[int, int]) -> list[int]:
    """n arrival times `period_ns` apart, with extra delay gaps[i] before message i."""
    out, t = [], T0_NS
    for i in range(n):
        t += period_ns + gaps.get(i, 0)
        out.append(t)
    return out


@pytest.mark.parametrize(("gaps", "count", "longest_ms"), [
    ({}, 0, 0), ({50: 25 * MS}, 1, 35), ({50: 100 * MS, 80: 500 * MS}, 2, 510),
    ({50: 15 * MS}, 0, 0),  # 2.5 periods is not a gap at factor 3
])
def test_gaps_are_intervals_longer_than_factor_periods(gaps: dict[int, int], count: int,
                                                       longest_ms: int) -> None:
    counter = GapCounter(factor=3.0, min_intervals=20)
    for t in _times(10 * MS, 100, gaps):
        counter.add(t)
    assert (counter.gaps, counter.longest_gap_ns // MS) == (count, longest_ms)
    assert counter.rate_hz == pytest.approx(100.0, rel=0.05)  # a late message counts


def test_nothing_is_judged_before_enough_intervals() -> None:
    counter = GapCounter(min_intervals=20)
    for t in _times(10 * MS, 15, {10: 1000 * MS}):
        counter.add(t)
    assert counter.gaps == 0


@given(st.lists(st.integers(1, 10**9), min_size=2, max_size=200))
def test_any_arrival_pattern_is_counted_without_error(intervals: list[int]) -> None:
    counter, t = GapCounter(), T0_NS
    for dt in intervals:
        t += dt
        counter.add(t)
    assert 0 <= counter.gaps <= len(intervals)
    assert counter.longest_gap_ns <= max(intervals)


def test_health_round_trips_through_custom_data() -> None:
    health = RecordingHealth((TopicGaps("/a", 10, 100.0, 2, 0.5, 1),
                              TopicGaps("/b", 5, 10.0, 0, 0.0, 0)), 3.0)
    back = RecordingHealth.from_custom_data(health.to_custom_data())
    assert back == health
    assert back.gaps == 2 and back.dropped == 1 and back.longest.topic == "/a"
    assert RecordingHealth.from_custom_data({}) is None
    assert RecordingHealth.from_custom_data({"uav_corridor.recording": "{bad"}) is None
    rows = dict(report_rows(health.figures()))
    assert rows["bag: gaps in the recording"] == "2, longest 0.500 s on /a"
    assert rows["bag: messages dropped by the recorder"] == "1"
    assert report_rows({}) == []


def test_recorder_counts_gaps_and_drops_into_the_bag_metadata(tmp_path: Path) -> None:
    """A 0.3 s hole in a 100 Hz topic and an image dropped by a full queue reach
    metadata.yaml (as rosbag2 Jazzy reads it), `bag info` and the health figures."""
    recorder = Recorder(tmp_path / "rec", TopicSelection(all_topics=True),
                        WriterOptions(max_file_duration_s=0.5), max_queue_bytes=200_000,
                        gap_exclude_regex="/phase$")
    recorder.add_topic("/pose", "geometry_msgs/msg/PoseStamped")
    recorder.add_topic("/image", "sensor_msgs/msg/Image")
    for i, t in enumerate(_times(10 * MS, 120, {60: 300 * MS})):
        recorder.record("/pose", serialize_message(pose_message(i, t)), t)
    assert not recorder.record("/image", serialize_message(image_message(0, T0_NS)), T0_NS)
    recorder.close()
    health = recorder.health()
    pose = next(t for t in health.topics if t.topic == "/pose")
    assert (pose.gaps, round(pose.longest_gap_s, 3), pose.dropped) == (1, 0.31, 0)
    assert next(t for t in health.topics if t.topic == "/image").dropped == 1

    meta = jazzy.read_metadata_yaml((tmp_path / "rec" / "metadata.yaml").read_text())
    assert RecordingHealth.from_custom_data(meta.custom_data) == health
    summary = BagReader(tmp_path / "rec").summary()
    assert RecordingHealth.from_custom_data(summary.custom_data) == health
    text = format_summary(summary)
    assert "Recording:         1 gaps (longest 0.310 s on /pose), 1 dropped by the recorder" \
        in text
    assert "/image: 0 gaps" in text and "1 dropped" in text
    # the last file alone carries the figures so far too
    last = sorted((tmp_path / "rec").glob("*.mcap"))[-1]
    assert RecordingHealth.from_custom_data(BagReader(last).summary().custom_data) == health


def test_bad_gap_exclude_regex(tmp_path: Path) -> None:
    from uav_corridor.bag.errors import BagConfigError

    with pytest.raises(BagConfigError, match="gap_exclude_regex"):
        Recorder(tmp_path / "x", TopicSelection(all_topics=True), gap_exclude_regex="(")


def test_a_lasting_rate_change_is_not_a_run_of_gaps() -> None:
    counter = GapCounter(factor=3.0, min_intervals=20)
    times = _times(10 * MS, 60, {})
    times += [times[-1] + k * 100 * MS for k in range(1, 60)]  # 100 Hz, then 10 Hz for good
    for t in times:
        counter.add(t)
    assert counter.gaps == 0
    assert counter.rate_hz == pytest.approx(10.0)


def test_bursts_of_a_timer_and_event_ticked_topic_are_not_gaps() -> None:
    """A setpoint published on a 10 ms timer and on each odometry: 0, 0, 10 ms, ... is its
    normal rhythm; a 200 ms stall is a gap."""
    counter = GapCounter(factor=3.0, min_intervals=20)
    t, times = T0_NS, []
    for k in range(300):
        t += (10 * MS if k % 3 == 0 else 100_000) + (200 * MS if k == 200 else 0)
        times.append(t)
    for t in times:
        counter.add(t)
    assert counter.gaps == 1 and counter.longest_gap_ns // MS == 200  # k = 200: 0.1 + 200 ms
