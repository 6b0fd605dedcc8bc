"""Corridor vision: segments -> vanishing points -> rotation -> principal lines -> offsets.

    from uav_corridor.common.camera_model import CameraModel
    from uav_corridor.vision import CorridorEstimator, EstimatorParams
    result = CorridorEstimator(camera, params).estimate(image)

Pure NumPy/OpenCV (no rclpy). The estimator (and OpenCV with it) is imported on first use, so
that importing the camera model or the types stays cheap.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from uav_corridor.vision.params import (
    ClassifyParams,
    CrossSectionParams,
    EstimatorParams,
    PrincipalLineParams,
    RansacParams,
    SegmentParams,
)
from uav_corridor.vision.types import (
    Axis,
    CorridorResult,
    FailureReason,
    InvalidImageError,
    InvalidSegmentsError,
    OffsetPrior,
    PrincipalLine,
    Quadrant,
    RotationResult,
    SegmentClass,
    SegmentSet,
    VisionError,
)

if TYPE_CHECKING:
    from uav_corridor.vision.estimator import CorridorEstimator

__all__ = [
    "Axis",
    "ClassifyParams",
    "CorridorEstimator",
    "CorridorResult",
    "CrossSectionParams",
    "EstimatorParams",
    "FailureReason",
    "InvalidImageError",
    "InvalidSegmentsError",
    "OffsetPrior",
    "PrincipalLine",
    "PrincipalLineParams",
    "Quadrant",
    "RansacParams",
    "RotationResult",
    "SegmentClass",
    "SegmentParams",
    "SegmentSet",
    "VisionError",
]


def __getattr__(name: str) -> Any:
    if name == "CorridorEstimator":
        from uav_corridor.vision.estimator import CorridorEstimator

        return CorridorEstimator
    raise AttributeError(f"module 'uav_corridor.vision' has no attribute {name!r}")
