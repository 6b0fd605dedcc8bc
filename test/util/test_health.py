"""Rate meters, sample windows and the health report of a node."""

from __future__ import annotations

import pytest

from uav_corridor.util.health import Health, Level, RateMeter, Window


def test_rate_meter_measures_over_its_window_and_survives_time_going_back() -> None:
    meter = RateMeter(window_s=1.0)
    for i in range(101):
        meter.tick(i * 0.01)
    assert meter.rate_hz(1.0) == pytest.approx(100.0)
    assert meter.rate_hz(5.0) == 0.0
    meter.tick(0.5)  # bag loop / sim reset
    assert meter.last_s() == 0.5


def test_window_percentiles() -> None:
    window = Window(size=100)
    assert window.percentile(50) != window.percentile(50)  # nan when empty
    for v in range(1, 201):
        window.add(float(v))
    assert len(window) == 100
    assert window.percentile(0) == 101.0 and window.percentile(100) == 200.0


def test_report_lists_counters_rates_and_windows() -> None:
    health = Health("node")
    health.count("dropped", 3)
    health.tick("frames", 0.0)
    health.tick("frames", 0.1)
    health.sample("latency_ms", 2.0)
    report = health.report(0.1, Level.WARN, "slow")
    assert report.level is Level.WARN and report.message == "slow"
    assert report.values["dropped count"] == "3"
    assert report.values["frames rate (Hz)"] == "10.00"
    assert report.values["latency_ms p99"] == "2"
