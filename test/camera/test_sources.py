"""Source strings, image sequences (order, loop, unreadable files) and video files."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from uav_corridor.camera.sources import (
    CaptureSource,
    ImageSequenceSource,
    SourceEndedError,
    SourceKind,
    SourceLostError,
    SourceOpenError,
    SourceSpec,
    SourceSpecError,
    UnreadableFrameError,
    list_images,
    natural_key,
    open_source,
    parse_source,
)


def level(image: np.ndarray) -> int:
    return round(float(image.mean()))


@pytest.mark.parametrize(("text", "kind", "target"), [
    ("0", SourceKind.DEVICE, 0),
    (" 2 ", SourceKind.DEVICE, 2),
    ("/dev/video1", SourceKind.DEVICE, "/dev/video1"),
    ("http://127.0.0.1:8090/stream.mjpg", SourceKind.STREAM, "http://127.0.0.1:8090/stream.mjpg"),
    ("rtsp://cam.local/live", SourceKind.STREAM, "rtsp://cam.local/live"),
    ("udp://@:5600", SourceKind.STREAM, "udp://@:5600"),
])
def test_parse_devices_and_streams(text: str, kind: SourceKind, target: object) -> None:
    assert parse_source(text) == SourceSpec(kind, target)


def test_parse_paths(image_dir: Path, video_file: Path) -> None:
    assert parse_source(str(image_dir)) == SourceSpec(SourceKind.IMAGES, str(image_dir))
    assert parse_source(f"file://{image_dir}").kind is SourceKind.IMAGES
    assert parse_source(str(image_dir / "*.png")).kind is SourceKind.IMAGES
    assert parse_source(str(image_dir / "frame_1.png")).kind is SourceKind.IMAGES
    assert parse_source(str(video_file)) == SourceSpec(SourceKind.VIDEO_FILE, str(video_file))


@pytest.mark.parametrize(("text", "match"), [
    ("", "empty source"), ("   ", "empty source"),
    ("/no/such/file.avi", "not a device, URL, existing file"),
])
def test_parse_rejects_what_names_nothing(text: str, match: str) -> None:
    with pytest.raises(SourceSpecError, match=match):
        parse_source(text)


@given(st.integers(min_value=0, max_value=10**6))
def test_any_integer_is_a_device_index(index: int) -> None:
    assert parse_source(str(index)) == SourceSpec(SourceKind.DEVICE, index)


@given(st.lists(st.integers(min_value=0, max_value=10**5), min_size=1, max_size=30,
                unique=True))
def test_natural_order_sorts_frame_numbers_numerically(numbers: list[int]) -> None:
    paths = [Path(f"/x/frame_{n}.png") for n in numbers]
    assert [int(p.stem.split("_")[1]) for p in sorted(paths, key=natural_key)] == \
        sorted(numbers)


def test_list_images_skips_other_files(image_dir: Path) -> None:
    (image_dir / "notes.txt").write_text("not an image")
    (image_dir / "sub").mkdir()
    assert [p.name for p in list_images(str(image_dir))] == \
        ["frame_1.png", "frame_2.png", "frame_10.png"]
    assert [p.name for p in list_images(str(image_dir / "frame_1*"))] == \
        ["frame_1.png", "frame_10.png"]


def test_image_sequence_reads_in_natural_order_and_loops(image_dir: Path) -> None:
    source = ImageSequenceSource(parse_source(str(image_dir)), loop=True)
    source.open()
    assert [level(source.read()) for _ in range(7)] == [10, 20, 100, 10, 20, 100, 10]


def test_image_sequence_without_loop_ends(image_dir: Path) -> None:
    source = ImageSequenceSource(parse_source(str(image_dir)), loop=False)
    source.open()
    assert [level(source.read()) for _ in range(3)] == [10, 20, 100]
    with pytest.raises(SourceEndedError, match="3 files"):
        source.read()


def test_unreadable_file_is_reported_then_skipped(image_dir: Path) -> None:
    (image_dir / "frame_3.png").write_bytes(b"\x89PNG broken")
    source = ImageSequenceSource(parse_source(str(image_dir)), loop=False)
    source.open()
    assert level(source.read()) == 10
    assert level(source.read()) == 20
    with pytest.raises(UnreadableFrameError, match=r"frame_3\.png"):
        source.read()
    assert level(source.read()) == 100


def test_sequence_of_only_broken_files_fails_to_open_after_a_pass(tmp_path: Path) -> None:
    (tmp_path / "a.png").write_bytes(b"junk")
    source = ImageSequenceSource(parse_source(str(tmp_path)), loop=True)
    source.open()
    with pytest.raises(UnreadableFrameError):
        source.read()
    with pytest.raises(SourceOpenError, match="can be decoded"):
        source.read()


def test_empty_directory_cannot_open(tmp_path: Path) -> None:
    source = open_source(parse_source(str(tmp_path)))
    with pytest.raises(SourceOpenError, match="no image files"):
        source.open()


def test_sequence_relists_files_at_each_pass(image_dir: Path,
                                             write_images: Callable[..., list[Path]]) -> None:
    source = ImageSequenceSource(parse_source(str(image_dir)), loop=True)
    source.open()
    assert [level(source.read()) for _ in range(3)] == [10, 20, 100]
    write_images(image_dir, {"frame_11.png": 110})
    assert [level(source.read()) for _ in range(4)] == [10, 20, 100, 110]


@pytest.mark.parametrize(("rate_hz", "period"), [(10.0, 0.1), (0.0, 1 / 30)])
def test_sequence_period(image_dir: Path, rate_hz: float, period: float) -> None:
    source = ImageSequenceSource(parse_source(str(image_dir)))
    assert source.period_s(rate_hz) == pytest.approx(period)


@pytest.mark.parametrize("loop", [True, False])
def test_video_file_reads_frames_and_loops_or_ends(video_file: Path, loop: bool) -> None:
    source = open_source(parse_source(str(video_file)), loop=loop)
    assert isinstance(source, CaptureSource)
    source.open()
    try:
        assert [round(level(source.read()) / 50) for _ in range(5)] == [0, 1, 2, 3, 4]
        if loop:
            assert level(source.read()) < 5  # rewound to the first frame
        else:
            with pytest.raises(SourceEndedError):
                source.read()
        assert source.period_s(0.0) == pytest.approx(1 / 25)  # the file's own frame rate
        assert source.period_s(50.0) == pytest.approx(1 / 50)
    finally:
        source.close()


def test_unreachable_stream_cannot_open(tcp_port: int) -> None:
    from uav_corridor.camera.sources import CaptureOptions

    source = open_source(parse_source(f"http://127.0.0.1:{tcp_port}/stream.mjpg"),
                         options=CaptureOptions(timeout_s=1.0))
    with pytest.raises(SourceOpenError, match="cannot open stream"):
        source.open()
    with pytest.raises(SourceLostError, match="not open"):
        source.read()
    assert source.period_s(30.0) is None  # live sources deliver at their own pace


def test_capture_source_refuses_image_sequences(image_dir: Path) -> None:
    with pytest.raises(SourceSpecError, match="image sequences"):
        CaptureSource(parse_source(str(image_dir)))
    with pytest.raises(SourceSpecError, match="image sequences only"):
        ImageSequenceSource(parse_source("0"))
