"""`uav-corridor bag info|play|record` as a user runs them (subprocesses)."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from uav_corridor.bag.info import format_time, human_size
from uav_corridor.bag.reader import BagReader

from ..bag.conftest import T0_NS, write_sample
from ..bag.rosbags_check import assert_rosbags_reads_what_bag_reader_reads


@pytest.fixture
def sample_bag(tmp_path: Path) -> Any:
    """test/bag's sample bags: every project type at known times."""
    def make(name: str = "sample.mcap", **kwargs: Any) -> tuple[Path, Any]:
        path = tmp_path / name
        return path, write_sample(path, **kwargs)

    return make


def _cli(*args: str, timeout_s: float = 60) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "uav_corridor", "bag", *args],
                          capture_output=True, text=True, timeout=timeout_s)


def _damaged(sample_bag: Any, tmp_path: Path, kind: str) -> tuple[Path, int]:
    path, _ = sample_bag(rounds=6)
    data = path.read_bytes()
    damaged = tmp_path / f"{kind}.mcap"
    damaged.write_bytes(data[: len(data) * 2 // 3] if kind == "cut" else data + b"\x00junk" * 9)
    return damaged, BagReader(damaged).summary().message_count


def test_info_prints_topics_counts_rates_and_compression(sample_bag: Any) -> None:
    path, written = sample_bag(rounds=11)
    result = _cli("info", str(path))
    assert result.returncode == 0, result.stderr
    out = result.stdout
    assert f"Messages:          {len(written)}" in out
    assert "Duration:          0.100014000s" in out  # 10 periods + the 14 us of the last round
    assert "Compression:       zstd" in out and "ROS Distro:        jazzy" in out
    assert "Start:             Jan 01 2024 00:00:00.000000000 (1704067200.000000000)" in out
    image = next(line for line in out.splitlines() if "/camera/image_raw" in line)
    assert "Type: sensor_msgs/msg/Image" in image and "Count: 11 " in image
    assert "Rate: 100.00 Hz" in image


@pytest.mark.parametrize("kind", ["cut", "garbage"])
def test_info_on_a_damaged_bag_reports_what_it_recovered(sample_bag: Any, tmp_path: Path,
                                                         kind: str) -> None:
    damaged, recovered = _damaged(sample_bag, tmp_path, kind)
    result = _cli("info", str(damaged))
    assert result.returncode == 1
    assert f"Messages:          {recovered}" in result.stdout
    (line,) = result.stderr.strip().splitlines()
    assert line.startswith("uav-corridor bag info: error:") and "is damaged" in line
    assert f"recovered {recovered} messages" in line
    assert ("truncated" if kind == "cut" else "unexpected data after the end") in line
    assert "Traceback" not in result.stderr


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["cut", "garbage"])
def test_play_on_a_damaged_bag_plays_what_it_recovered_and_fails(
        sample_bag: Any, tmp_path: Path, kind: str) -> None:
    damaged, recovered = _damaged(sample_bag, tmp_path, kind)
    result = _cli("play", str(damaged), "--rate", "0", "--delay", "0")
    assert result.returncode == 1, result.stderr
    last = result.stderr.strip().splitlines()[-1]
    assert last.startswith("uav-corridor bag play: error:") and "is damaged" in last
    assert "Traceback" not in result.stderr
    # /clock is not played from the bag (the player publishes its own)
    clock_msgs = sum(1 for m in BagReader(damaged).messages() if m.topic == "/clock")
    assert f"played the {recovered - clock_msgs} messages that were recovered" in last


@pytest.mark.slow
def test_play_a_good_bag_exits_0(sample_bag: Any) -> None:
    path, _ = sample_bag(rounds=3)
    result = _cli("play", str(path), "--delay", "0", "--topics", "/mocap/uav/pose")
    assert result.returncode == 0, result.stderr
    assert "played 3 messages" in result.stderr


@pytest.mark.parametrize(("args", "message"), [
    (("info", "/no/such/bag"), "no bag at"),
    (("play", "/no/such/bag"), "no bag at"),
    (("record",), "nothing to record"),
])
def test_usage_errors_are_one_line_and_exit_2(args: tuple[str, ...], message: str) -> None:
    result = _cli(*args)
    assert result.returncode == 2
    assert message in result.stderr and "Traceback" not in result.stderr


@pytest.mark.slow
def test_record_until_ctrl_c(tmp_path: Path) -> None:
    out = tmp_path / "cli_bag"
    proc = subprocess.Popen([sys.executable, "-m", "uav_corridor", "bag", "record", "-o",
                             str(out), "/rosout"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 30
    while not list(out.glob("*.mcap")) and time.monotonic() < deadline:
        time.sleep(0.1)  # the node's own /rosout lines make the topic appear
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=30)
    assert proc.returncode == 0, stderr
    assert "recorded" in stdout and str(out) in stdout
    assert not BagReader(out).summary().problems
    # what `bag record` wrote opens in rosbags too, same topics, counts and values (0 or 1
    # /rosout lines arrive before the Ctrl-C, and the camera mount's /tf_static with them)
    assert assert_rosbags_reads_what_bag_reader_reads(out) == BagReader(out).summary() \
        .message_count


@pytest.mark.parametrize(("size", "text"), [(0, "0 B"), (1536, "1.5 KiB"),
                                            (5 * 1024**3, "5.0 GiB")])
def test_human_size(size: int, text: str) -> None:
    assert human_size(size) == text


def test_format_time_is_utc_with_nanoseconds() -> None:
    assert format_time(T0_NS + 5) == "Jan 01 2024 00:00:00.000000005 (1704067200.000000005)"
