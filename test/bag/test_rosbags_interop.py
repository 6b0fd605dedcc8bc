"""Bags from other tools (written with rosbags) read by BagReader and `bag info`; every bag
the project writes read by rosbags (test/bag/rosbags_check.py)."""

from __future__ import annotations

import subprocess
import sys
from collections import Counter
from pathlib import Path
from typing import Any

import pytest
from rclpy.qos import ReliabilityPolicy

from uav_corridor.bag.errors import BagFormatError
from uav_corridor.bag.reader import BagReader
from uav_corridor.bag.writer import WriterOptions
from uav_corridor.ros.bag_qos import profiles_from_yaml

from .rosbags_bags import KIND_PARAMS, Kind, storage_file, write_with_rosbags
from .rosbags_check import assert_rosbags_reads_what_bag_reader_reads

ROOT = Path(__file__).resolve().parents[2]


def _check_reads(path: Path, kind: Kind, written: list[tuple[str, Any, int]]) -> None:
    reader = BagReader(path)
    summary = reader.summary()
    assert not summary.problems, summary.problems
    assert summary.storage_id == kind.storage
    assert (summary.compression_mode, summary.compression_format) == (
        (kind.compression, kind.compressor) if kind.compression else ("", ""))
    assert {t.name: t.message_count for t in summary.topics} == Counter(
        t for t, _, _ in written)
    pose = next(t for t in summary.topics if t.name == "/mocap/uav/pose")
    (profile,) = profiles_from_yaml(pose.offered_qos_profiles)  # v8 integers or v9 names
    assert profile.reliability == ReliabilityPolicy.BEST_EFFORT
    assert (summary.start_ns, summary.end_ns) == (written[0][2], written[-1][2])
    got = list(reader.read())
    assert [(m.topic, m.time_ns) for m in got] == [(t, ns) for t, _, ns in written]
    assert all(m.message == w for m, (_, w, _) in zip(got, written, strict=True))
    assert not reader.problems and not reader.warnings


@pytest.mark.parametrize("kind", KIND_PARAMS)
def test_rosbags_written_bag_directory_reads_with_the_right_counts_and_values(
        tmp_path: Path, kind: Kind, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "bag"
    written = write_with_rosbags(path, kind, monkeypatch)
    _check_reads(path, kind, written)


@pytest.mark.parametrize("kind", KIND_PARAMS)
def test_the_storage_file_alone_reads_too(tmp_path: Path, kind: Kind,
                                          monkeypatch: pytest.MonkeyPatch) -> None:
    """No metadata.yaml: what the file says (MCAP's rosbag2 record) or the data itself
    (compressed frames, sqlite3) tells the reader how it is compressed."""
    path = tmp_path / "bag"
    written = write_with_rosbags(path, kind, monkeypatch)
    _check_reads(storage_file(path), kind, written)


@pytest.mark.parametrize("kind", KIND_PARAMS)
def test_bag_info_shows_storage_compression_and_counts(tmp_path: Path, kind: Kind,
                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "bag"
    written = write_with_rosbags(path, kind, monkeypatch)
    result = subprocess.run([sys.executable, "-m", "uav_corridor", "bag", "info", str(path)],
                            capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert result.returncode == 0, result.stderr
    out = result.stdout
    assert f"Messages:          {len(written)}" in out
    assert f"Storage id:        {kind.storage}" in out
    compression = next(line for line in out.splitlines() if line.startswith("Compression:"))
    if kind.compression:
        assert f"{kind.compressor} per {kind.compression}" in compression
    else:
        assert "per" not in compression
    image = next(line for line in out.splitlines() if "/camera/image_raw" in line)
    assert "Count: 5 " in image and "Rate: 10.00 Hz" in image


def test_a_file_compressed_file_that_is_not_zstd_inside_is_refused_clearly(
        tmp_path: Path) -> None:
    import zstandard

    path = tmp_path / "x.mcap.zstd"
    path.write_bytes(zstandard.ZstdCompressor().compress(b"not a bag at all" * 10))
    with pytest.raises(BagFormatError, match="not an MCAP file"):
        BagReader(path)
    damaged = tmp_path / "y.mcap.zstd"
    damaged.write_bytes(zstandard.ZstdCompressor().compress(b"x" * 1000)[:12])
    with pytest.raises(BagFormatError, match=r"zstd file-compressed file.*damaged or cut"):
        BagReader(damaged)


# --- every bag the project writes, read by rosbags ---------------------------------------


def test_the_sample_bag_reads_with_rosbags() -> None:
    assert assert_rosbags_reads_what_bag_reader_reads(ROOT / "bags" / "corridor_flight.mcap") \
        > 5000


@pytest.mark.parametrize("options", [WriterOptions(), WriterOptions(compression="lz4"),
                                     WriterOptions(max_file_duration_s=0.02)],
                         ids=["file", "lz4", "split-directory"])
def test_bag_writer_output_reads_with_rosbags(sample_bag: Any, options: WriterOptions) -> None:
    path, written = sample_bag("out" if options.splits else "out.mcap", rounds=5,
                               options=options)
    assert assert_rosbags_reads_what_bag_reader_reads(path) == len(written)
