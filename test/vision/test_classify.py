"""Orientation-histogram split into vertical, horizontal and diagonal segments."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uav_corridor.vision import ClassifyParams, SegmentClass
from uav_corridor.vision.classify import classify, orientations


def _segments(angles_deg: list[float], length: float = 40.0) -> np.ndarray:
    """Segments centred on (160, 120) with these image orientations (0 = along +u)."""
    a = np.radians(angles_deg)
    d = 0.5 * length * np.column_stack((np.cos(a), np.sin(a)))
    return np.hstack((160 - d, 160 + d))


@pytest.mark.parametrize("roll_deg", [-20.0, -8.0, 0.0, 5.0, 20.0])
def test_split_follows_the_vertical_peak_under_roll(roll_deg: float) -> None:
    # a vertical cluster (many, long), a horizontal pair and diagonals, all rolled
    base = [90, 91, 89, 90.5, 92, 88, 0, 1, 35, 140, 60]
    lines = _segments([a + roll_deg for a in base])
    lines[:6] = _segments([a + roll_deg for a in base[:6]], length=120.0)
    labels, theta_v = classify(lines, ClassifyParams())
    assert math.degrees(theta_v) == pytest.approx(90 + roll_deg, abs=1.5)
    assert list(labels) == [SegmentClass.VERTICAL] * 6 + [SegmentClass.HORIZONTAL] * 2 + \
        [SegmentClass.DIAGONAL] * 3


def test_tolerances_decide_the_classes() -> None:
    lines = _segments([90, 90, 90, 70, 15])
    tight = classify(lines, ClassifyParams(vertical_tolerance_rad=0.1,
                                           horizontal_tolerance_rad=0.1))[0]
    loose = classify(lines, ClassifyParams(vertical_tolerance_rad=0.4,
                                           horizontal_tolerance_rad=0.3))[0]
    assert tight[3] == SegmentClass.DIAGONAL and loose[3] == SegmentClass.VERTICAL
    assert tight[4] == SegmentClass.DIAGONAL and loose[4] == SegmentClass.HORIZONTAL


def test_no_vertical_lines_falls_back_to_the_image_vertical() -> None:
    labels, theta_v = classify(_segments([0, 2, 178, 45]), ClassifyParams())
    assert theta_v == pytest.approx(math.pi / 2)
    assert list(labels[:3]) == [SegmentClass.HORIZONTAL] * 3
    assert classify(np.zeros((0, 4)), ClassifyParams())[0].shape == (0,)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(0, 180), min_size=1, max_size=30), st.floats(-15, 15))
def test_labels_do_not_depend_on_segment_direction_or_position(angles: list[float],
                                                               shift: float) -> None:
    lines = _segments(angles)
    flipped = lines[:, [2, 3, 0, 1]] + shift
    assert np.array_equal(classify(lines, ClassifyParams())[0],
                          classify(flipped, ClassifyParams())[0])
    theta, length = orientations(flipped)
    assert np.all((theta >= 0) & (theta < math.pi)) and np.allclose(length, 40.0)
