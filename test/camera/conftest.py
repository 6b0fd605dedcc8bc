"""Image directories and video files written on the fly for the camera tests."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
import pytest


def write_levels(directory: Path, names_levels: dict[str, int],
                 shape: tuple[int, int] = (48, 64)) -> list[Path]:
    """One uniform grey image per name (the level identifies the frame when read back)."""
    directory.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, level in names_levels.items():
        path = directory / name
        assert cv2.imwrite(str(path), np.full((*shape, 3), level, np.uint8))
        paths.append(path)
    return paths


@pytest.fixture
def write_images() -> Callable[..., list[Path]]:
    return write_levels


@pytest.fixture
def image_dir(tmp_path: Path) -> Path:
    """frame_1, frame_2, frame_10 at levels 10, 20, 100 (natural order 1, 2, 10)."""
    write_levels(tmp_path / "frames", {"frame_10.png": 100, "frame_2.png": 20,
                                       "frame_1.png": 10})
    return tmp_path / "frames"


@pytest.fixture
def video_file(tmp_path: Path) -> Path:
    """Five 64x48 MJPG frames at 25 fps, levels 0, 50, ..., 200."""
    path = tmp_path / "clip.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 25, (64, 48))
    assert writer.isOpened()
    for i in range(5):
        writer.write(np.full((48, 64, 3), 50 * i, np.uint8))
    writer.release()
    return path
