"""Input checks and line segment detection (EDLines / LSD)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from uav_corridor.vision import InvalidImageError, SegmentParams
from uav_corridor.vision.segments import SegmentDetector, to_gray


def _boxes(width: int = 320, height: int = 240) -> np.ndarray:
    """Two dark rectangles on a light background: 8 straight edges of known place."""
    image = np.full((height, width), 200, np.uint8)
    cv2.rectangle(image, (40, 30), (140, 200), 40, -1)
    cv2.rectangle(image, (180, 60), (290, 120), 60, -1)
    return image


@pytest.mark.parametrize(("image", "match"), [
    (None, "is None"),
    ([[1, 2], [3, 4]], "numpy array"),
    (np.zeros((40, 40), np.float32), "uint8"),
    (np.zeros((40, 40), np.uint16), "16-bit"),
    (np.zeros((40, 40, 4), np.uint8), "4-channel"),
    (np.zeros((40, 40, 2), np.uint8), "shape"),
    (np.zeros((0, 40), np.uint8), "empty"),
    (np.zeros((4, 4, 4, 3), np.uint8), "shape"),
])
def test_bad_images_raise_a_clear_value_error(image: object, match: str) -> None:
    with pytest.raises(InvalidImageError, match=match):
        to_gray(image)
    assert issubclass(InvalidImageError, ValueError)


def test_gray_colour_and_single_channel_images_are_accepted() -> None:
    gray = _boxes()
    colour = cv2.cvtColor(gray, cv2.COLOR_GRAY2BGR)
    assert np.array_equal(to_gray(gray), gray)
    assert np.array_equal(to_gray(colour), gray)
    assert np.array_equal(to_gray(gray[:, :, None]), gray)
    strided = np.ascontiguousarray(colour[:, ::-1])[:, ::-1]      # a non-contiguous view
    assert to_gray(strided).flags["C_CONTIGUOUS"]


@pytest.mark.parametrize("detector", ["edlines", "lsd"])
def test_detector_finds_the_rectangle_edges(detector: str) -> None:
    lines = SegmentDetector(SegmentParams(detector=detector)).detect(_boxes())
    assert lines.dtype == np.float64 and lines.shape[1] == 4
    d = lines[:, 2:] - lines[:, :2]
    length = np.hypot(d[:, 0], d[:, 1])
    # the 170 px long left edge of the first box (x = 40) is found, nearly in one piece
    vertical = np.abs(d[:, 0]) < 0.05 * length
    near_left = vertical & (np.abs(lines[:, 0] - 40) < 2.5) & (np.abs(lines[:, 2] - 40) < 2.5)
    assert near_left.any() and length[near_left].max() > 140
    horizontal = np.abs(d[:, 1]) < 0.05 * length
    assert horizontal.sum() >= 3 and vertical.sum() >= 3


def test_length_filter_and_cap_keep_the_longest() -> None:
    image = _boxes()
    for i in range(12):                                    # short marks
        cv2.line(image, (20 + 25 * i, 220), (30 + 25 * i, 220), 0, 2)
    every = SegmentDetector(SegmentParams(min_length_px=4)).detect(image)
    long_only = SegmentDetector(SegmentParams(min_length_px=30)).detect(image)
    capped = SegmentDetector(SegmentParams(min_length_px=4, max_segments=8)).detect(image)

    def lengths(x: np.ndarray) -> np.ndarray:
        return np.hypot(*(x[:, 2:] - x[:, :2]).T)

    assert len(every) > len(long_only) > 0
    assert lengths(long_only).min() >= 30
    assert len(capped) == 8
    assert lengths(capped).min() >= np.sort(lengths(every))[-8] - 1e-9


def test_uniform_image_has_no_segments() -> None:
    assert len(SegmentDetector(SegmentParams()).detect(np.full((60, 80), 90, np.uint8))) == 0


def test_unknown_detector_is_rejected() -> None:
    with pytest.raises(ValueError, match="unknown detector"):
        SegmentDetector(SegmentParams(detector="hough"))
