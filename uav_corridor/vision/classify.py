"""Orientation-histogram split into vertical, horizontal and diagonal segments (seed 2.1.3).

The vertical reference is the strongest peak of the length-weighted orientation histogram
within `max_roll_rad` of the image vertical, so a rolled camera still splits correctly;
horizontal is the image direction perpendicular to it. The classes only guide the hypothesis
sampling of the vanishing-point search: the consensus counts every segment.
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np

from uav_corridor.vision.params import ClassifyParams
from uav_corridor.vision.types import SegmentClass


def orientations(lines: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Undirected image orientation in [0, pi) (0 = along +u, pi/2 = along v) and length."""
    d = lines[:, 2:] - lines[:, :2]
    return np.arctan2(d[:, 1], d[:, 0]) % math.pi, np.hypot(d[:, 0], d[:, 1])


@cache
def _histogram_layout(bins: int, max_roll_rad: float) -> tuple[np.ndarray, np.ndarray]:
    """Bin centres and the bins within max_roll of the image vertical."""
    centres = (np.arange(bins) + 0.5) * (math.pi / bins)
    return centres, np.flatnonzero(np.abs(centres - math.pi / 2) <= max_roll_rad)


def vertical_reference(theta: np.ndarray, length: np.ndarray, params: ClassifyParams) -> float:
    """The image orientation of vertical lines: the histogram peak near pi/2 (radians),
    refined to the length-weighted mean orientation of the segments in the peak bin and its
    neighbours."""
    bins = params.histogram_bins
    centres, window = _histogram_layout(bins, params.max_roll_rad)
    index = np.minimum((theta * (bins / math.pi)).astype(np.intp), bins - 1)
    hist = np.bincount(index, weights=length, minlength=bins)
    smooth = np.convolve(np.concatenate((hist[-1:], hist, hist[:1])), _BOX3, "valid")
    if len(window) == 0 or not smooth[window].any():
        return math.pi / 2
    peak = centres[window[np.argmax(smooth[window])]]
    w = length * (np.abs(theta - peak) <= 1.5 * math.pi / bins)
    total = float(w.sum())
    return float(theta @ w) / total if total > 0 else float(peak)


def classify(lines: np.ndarray, params: ClassifyParams) -> tuple[np.ndarray, float]:
    """(N,) int8 SegmentClass labels and the vertical reference orientation (radians)."""
    theta, length = orientations(lines)
    return classify_orientations(theta, length, params)


def classify_orientations(theta: np.ndarray, length: np.ndarray,
                          params: ClassifyParams) -> tuple[np.ndarray, float]:
    """`classify` from the segments' orientations in [0, pi) and lengths."""
    if len(theta) == 0:
        return np.zeros(0, np.int8), math.pi / 2
    theta_v = vertical_reference(theta, length, params)
    off_v = np.abs((theta - theta_v + math.pi / 2) % math.pi - math.pi / 2)   # in [0, pi/2]
    labels = np.full(len(theta), SegmentClass.DIAGONAL, np.int8)
    labels[off_v >= math.pi / 2 - params.horizontal_tolerance_rad] = SegmentClass.HORIZONTAL
    labels[off_v <= params.vertical_tolerance_rad] = SegmentClass.VERTICAL
    return labels, theta_v


_BOX3 = np.ones(3)
