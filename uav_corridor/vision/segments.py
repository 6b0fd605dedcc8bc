"""Line segments: input checks, EDLines / LSD detection, length filter (seed 2.1.2).

OpenCV does the detection (`cv2.ximgproc.createEdgeDrawing` + `detectLines`, or
`cv2.createLineSegmentDetector`); this module only checks the image, converts it to 8-bit gray
and keeps the longest segments.
"""

from __future__ import annotations

import cv2
import numpy as np

from uav_corridor.vision.params import SegmentParams
from uav_corridor.vision.types import InvalidImageError

#: Smallest image side the pipeline accepts (smaller: ok=False, "image too small").
MIN_IMAGE_SIDE_PX = 32


def to_gray(image: object) -> np.ndarray:
    """An HxW or HxWx3 (BGR) uint8 image as a C-contiguous HxW gray image.

    Raises InvalidImageError (a ValueError) for anything else: None, non-arrays, other dtypes
    (16-bit, float), other channel counts (BGRA: convert first), empty arrays.
    """
    if image is None:
        raise InvalidImageError("image is None")
    if not isinstance(image, np.ndarray):
        raise InvalidImageError(f"image must be a numpy array, got {type(image).__name__}")
    if image.dtype != np.uint8:
        raise InvalidImageError(f"image must be 8-bit (uint8), got {image.dtype} "
                                "(scale 16-bit or float images to uint8 first)")
    if image.size == 0:
        raise InvalidImageError(f"image is empty (shape {image.shape})")
    if image.ndim == 3 and image.shape[2] == 1:
        image = image[:, :, 0]
    if image.ndim == 2:
        return np.ascontiguousarray(image)
    if image.ndim == 3 and image.shape[2] == 3:
        return cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_BGR2GRAY)
    channels = image.shape[2] if image.ndim == 3 else None
    raise InvalidImageError(
        f"image must be HxW gray or HxWx3 BGR, got shape {image.shape}"
        + (" (4-channel: convert BGRA with cv2.cvtColor first)" if channels == 4 else ""))


class SegmentDetector:
    """EDLines or LSD with the configured thresholds; one instance per thread."""

    def __init__(self, params: SegmentParams) -> None:
        self.params = params
        if params.detector == "edlines":
            self._ed = cv2.ximgproc.createEdgeDrawing()
            ed_params = cv2.ximgproc.EdgeDrawing.Params()
            ed_params.GradientThresholdValue = int(params.gradient_threshold)
            ed_params.AnchorThresholdValue = int(params.anchor_threshold)
            ed_params.Sigma = float(params.sigma)
            ed_params.LineFitErrorThreshold = float(params.line_fit_error_px)
            ed_params.MinLineLength = max(2, round(params.min_length_px))
            ed_params.NFAValidation = bool(params.nfa_validation)
            self._ed.setParams(ed_params)
        elif params.detector == "lsd":
            self._lsd = cv2.createLineSegmentDetector()
        else:
            raise ValueError(f"unknown detector {params.detector!r} (edlines or lsd)")

    def detect_raw(self, gray: np.ndarray) -> np.ndarray:
        """OpenCV's detector alone: (N, 4) float32 end points x1, y1, x2, y2 (pixels)."""
        if self.params.detector == "edlines":
            self._ed.detectEdges(gray)
            lines = self._ed.detectLines()
        else:
            lines = self._lsd.detect(gray)[0]
        if lines is None:
            return np.zeros((0, 4), np.float32)
        return lines.reshape(-1, 4)

    def detect(self, gray: np.ndarray) -> np.ndarray:
        """(N, 4) float64 segments at least `min_length_px` long, the longest first, at most
        `max_segments` of them (pixels, as detected: not undistorted)."""
        lines = self.detect_raw(gray).astype(np.float64)
        d = lines[:, 2:] - lines[:, :2]
        length = np.hypot(d[:, 0], d[:, 1])
        keep = np.flatnonzero(length >= self.params.min_length_px)
        if len(keep) > self.params.max_segments:
            keep = keep[np.argsort(-length[keep], kind="stable")[: self.params.max_segments]]
        return lines[keep]
