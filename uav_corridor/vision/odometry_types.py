"""The visual odometry's parameters, inputs and results (`vision.odometry`).

Frames: camera optical (x right, y down, z forward), corridor k (x ahead, y left, z up).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

import numpy as np

from uav_corridor.util.config import param


class OdometryFailure(enum.Enum):
    FIRST_FRAME = "first frame"
    GAP = "gap since the previous frame"
    TOO_FEW_TRACKS = "too few tracks"
    NO_POSE = "no pose from the tracks"
    NO_OFFSETS = "no offsets to start from"
    IMAGE_CHANGED = "image size changed"


class OdometryError(ValueError):
    """Inputs the odometry cannot use (wrong image, non-finite geometry)."""


@dataclass(frozen=True)
class TrackerParams:
    max_features: int = param(200, "most features tracked at once", min=8, max=2000)
    redetect_below: int = param(120, "detect new features when fewer are tracked", min=0,
                                max=2000)
    quality_level: float = param(0.01, "Shi-Tomasi quality, fraction of the best corner",
                                 min=1e-4, max=1.0)
    min_distance_px: float = param(8.0, "minimum distance between features", min=1.0,
                                   max=100.0, unit="px")
    block_size: int = param(5, "corner detector window", min=3, max=31)
    window_px: int = param(15, "Lucas-Kanade window side", min=5, max=101, unit="px")
    pyramid_levels: int = param(3, "Lucas-Kanade pyramid levels above the image", min=0,
                                max=8)
    max_forward_backward_px: float = param(0.5, "a track whose backward track misses its "
                                           "start by more is dropped", min=0.01, max=10.0,
                                           unit="px")
    vanishing_point_mask_px: float = param(20.0, "no features detected this close to the "
                                           "vanishing point (too far to range)", min=0.0,
                                           max=500.0, unit="px")


@dataclass(frozen=True)
class OdometryParams:
    tracker: TrackerParams = field(default_factory=TrackerParams)
    min_depth_m: float = param(0.2, "tracks nearer than this along the corridor are not used",
                               min=0.0, max=100.0, unit="m")
    max_depth_m: float = param(7.0, "tracks farther than this along the corridor are not used",
                               min=0.5, max=1000.0, unit="m")
    plane_margin: float = param(0.05, "a track whose two nearest planes are within this "
                                "fraction of ray length is on an edge: not used", min=0.0,
                                max=1.0)
    pixel_noise_px: float = param(1.0, "tracking noise per point (the error model)",
                                  min=0.01, max=10.0, unit="px")
    reprojection_px: float = param(2.0, "RANSAC inlier threshold of the pose solve",
                                   min=0.1, max=50.0, unit="px")
    max_rotation_change_rad: float = param(0.1, "a solved rotation further than this from "
                                           "the vision's is refused", min=0.001, max=3.0,
                                           unit="rad")
    min_tracks: int = param(8, "fewer usable tracks: no displacement", min=2, max=1000)
    keyframe_distance_m: float = param(1.0, "a frame this far from its keyframe becomes the "
                                       "next keyframe", min=0.01, max=100.0, unit="m")
    keyframe_keep: float = param(0.5, "a frame keeping fewer than this fraction of its "
                                 "keyframe's usable tracks becomes the next keyframe",
                                 min=0.0, max=1.0)
    max_interval_s: float = param(1.0, "frames further apart restart the tracking", min=0.01,
                                  max=60.0, unit="s")
    keyframe_blend: float = param(0.3, "weight of the vision's rotation and offsets in a new "
                                  "keyframe's geometry (the rest: the pose solved from the "
                                  "previous keyframe), smoothing the vision's noise",
                                  min=0.0, max=1.0)


@dataclass(frozen=True)
class FrameGeometry:
    """What the corridor vision found in one frame: the camera's pose in the corridor
    (x unknown). `y_m`, `z_m` = y_r W/2, z_r H/2 of the camera; NaN when the vision found
    the rotation but not the offsets (the odometry then ranges from its own pose)."""

    stamp_s: float
    rotation_c_from_k: np.ndarray  # (3, 3)
    y_m: float
    z_m: float

    @property
    def has_offsets(self) -> bool:
        return not (math.isnan(self.y_m) or math.isnan(self.z_m))

    def check(self) -> None:
        r = np.asarray(self.rotation_c_from_k, float)
        if r.shape != (3, 3) or not np.all(np.isfinite(r)) or not math.isfinite(self.stamp_s) \
                or math.isinf(self.y_m) or math.isinf(self.z_m) or \
                math.isnan(self.y_m) != math.isnan(self.z_m):
            raise OdometryError("frame geometry must be finite (y, z both NaN when unknown), "
                                "rotation 3x3")
        if not np.allclose(r @ r.T, np.eye(3), atol=1e-3):
            raise OdometryError("rotation_c_from_k is not a rotation")


@dataclass(frozen=True)
class OdometryStep:
    """One frame's result. `travelled_m` is the camera's displacement along the corridor
    (positive towards the far end) since the odometry started, chained over keyframes;
    `since_keyframe_m` the part measured from the current keyframe, with this frame's
    1-sigma error `std_m`; `drift_var_m2` the variance accumulated by the keyframe changes
    so far (each change freezes one such error). `continuous` is False when the chain broke
    (first frame, a gap, too few tracks): `travelled_m` then restarts from its last value
    and the displacement since the previous frame is unknown."""

    stamp_s: float
    ok: bool
    reason: OdometryFailure | None = None
    travelled_m: float = 0.0
    since_keyframe_m: float = math.nan
    std_m: float = math.nan
    drift_var_m2: float = 0.0
    continuous: bool = False
    keyframe: int = 0
    new_keyframe: bool = False
    tracks: int = 0  # features tracked into this frame
    used: int = 0  # tracks ranged in the keyframe, in the depth range
    inliers: int = 0  # tracks consistent with the solved pose
    per_plane: tuple[int, int, int, int] = (0, 0, 0, 0)
    timings_ms: dict[str, float] = field(default_factory=dict)
    camera_y_m: float = math.nan  # the solved pose's lateral position (corridor frame)
    camera_z_m: float = math.nan  # and vertical
