"""The soak benchmark's analysis: memory growth, counter trends, rates per minute, the bag."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from uav_corridor.tools.flights.soak import (
    Sample,
    check_bag,
    counter_trends,
    diagnostics_counters,
    memory_growth,
    rates_per_minute,
)


def samples(rss: dict[str, list[float]], step_s: float = 10.0) -> list[Sample]:
    n = len(next(iter(rss.values())))
    return [Sample(float(i), i * step_s, {k: v[i] for k, v in rss.items()},
                   {"bag_recorder": {"queued bytes": 100.0 * i, "dropped": 0.0}})
            for i in range(n)]


def test_growth_is_measured_after_the_warm_up_with_medians_of_the_edges() -> None:
    flat = [300.0, 50.0, 100.0, 101.0, 99.0, 100.0, 102.0, 100.0, 101.0, 99.0]
    leak = [10.0, 20.0, 100.0, 104.0, 108.0, 112.0, 116.0, 120.0, 124.0, 128.0]
    growth = {g.node: g for g in memory_growth(samples({"flat": flat, "leak": leak}), 20.0)}
    assert growth["flat"].after_warmup_mb == 100.0 and growth["flat"].fraction == 0.0
    assert growth["leak"].after_warmup_mb == 104.0 and growth["leak"].end_mb == 124.0
    assert growth["leak"].fraction == pytest.approx(20 / 104)
    assert growth["leak"].peak_mb == 128.0


def test_nodes_with_too_few_samples_after_the_warm_up_are_left_out() -> None:
    assert memory_growth(samples({"late": [1.0] * 8}), warmup_s=40.0) == []


def test_counter_trends_report_first_last_and_largest_after_the_warm_up() -> None:
    trends = counter_trends(samples({"x": [1.0] * 6}), warmup_s=20.0)
    assert trends["bag_recorder: queued bytes"] == (200.0, 500.0, 500.0)
    assert trends["bag_recorder: dropped"] == (0.0, 0.0, 0.0)


def test_only_queue_and_drop_figures_are_kept_as_numbers() -> None:
    values = {"dropped count": "3", "queued bytes": "392", "published rate (Hz)": "12.0",
              "lost count": "1", "last error": "lost the stream", "written": "19813",
              "pairing discarded": "140", "frames_sent": "2428", "latency_ms p99": "62",
              "/mission/phase rate (Hz)": "0", "pairing late": "9"}
    assert diagnostics_counters(values) == {"dropped count": 3.0, "queued bytes": 392.0,
                                            "lost count": 1.0, "written": 19813.0,
                                            "pairing discarded": 140.0, "pairing late": 9.0}


def test_rates_per_full_minute_and_their_spread() -> None:
    steady = [i / 100.0 for i in range(100 * 185)]  # 100 Hz for 185 s
    bursty = [i / 10.0 for i in range(600)] + [60 + i / 20.0 for i in range(1200)]
    rates = {r.topic: r for r in rates_per_minute({"a": steady, "b": bursty}, 0.0, 185.0)}
    assert rates["a"].per_minute_hz == (100.0, 100.0, 100.0)  # the partial minute is left out
    assert rates["a"].spread == 0.0
    assert rates["b"].per_minute_hz == (10.0, 20.0, 0.0)
    assert rates["b"].median_hz == 10.0 and rates["b"].spread == 1.0
    empty = rates_per_minute({"c": []}, 0.0, 30.0)[0]
    assert empty.per_minute_hz == () and math.isnan(empty.spread) and math.isnan(empty.trend)


def test_the_trend_compares_the_last_minutes_with_the_first_after_the_warm_up() -> None:
    from uav_corridor.tools.flights.soak import Rates

    assert Rates("flat", (50.0, 100.0, 101.0, 99.0, 100.0, 98.0, 102.0, 100.0)).trend == \
        pytest.approx(1.0)
    fading = Rates("fading", (100.0, 100.0, 100.0, 100.0, 80.0, 70.0, 60.0))
    assert fading.trend == pytest.approx(0.7)
    assert math.isnan(Rates("short", (100.0,) * 6).trend)


def write_bag(path: Path, gap_at: float | None = None) -> None:
    from nav_msgs.msg import Odometry

    from uav_corridor.bag.writer import BagWriter
    from uav_corridor.ros.conversions.stamps import s_to_stamp

    with BagWriter(path) as writer:
        writer.add_topic("/sim/ground_truth", "nav_msgs/msg/Odometry")
        for i in range(500):
            t = i / 100.0
            if gap_at is not None and gap_at <= t < gap_at + 0.5:
                continue
            msg = Odometry()
            msg.header.stamp = s_to_stamp(t)
            writer.write_message("/sim/ground_truth", msg, int(t * 1e9))


def test_a_whole_bag_is_read_back_and_its_gaps_found(tmp_path: Path) -> None:
    write_bag(tmp_path / "good")
    check, stamps = check_bag(tmp_path / "good")
    assert check.readable and check.messages == 500 and not check.problems
    assert check.truth_gap_s == pytest.approx(0.01) and check.duration_s == pytest.approx(4.99)
    assert check.truth_fraction == pytest.approx(1.0)
    assert len(stamps["/sim/ground_truth"]) == 500
    write_bag(tmp_path / "gappy", gap_at=2.0)
    gappy = check_bag(tmp_path / "gappy")[0]
    assert gappy.truth_gap_s == pytest.approx(0.51) and gappy.truth_fraction == pytest.approx(0.9)


def test_a_cut_bag_is_not_complete(tmp_path: Path) -> None:
    write_bag(tmp_path / "bag")
    mcap = next((tmp_path / "bag").glob("*.mcap"))
    data = mcap.read_bytes()
    mcap.write_bytes(data[: len(data) // 3])  # inside the chunk
    check, _ = check_bag(tmp_path / "bag")
    assert not check.readable and check.problems and check.messages < 500
