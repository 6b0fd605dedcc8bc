"""Which camera model a vision node uses for an image: the newest CameraInfo, else parameters.

The vision nodes get the intrinsics from /camera/camera_info. Until the first one arrives (a
driver without camera_info, or a late CameraInfo), `CameraModelTracker` waits up to
`wait_s` after the first image, then uses the fallback parameters. A model of another size
than the image is scaled to the image size (a resized stream with full-size calibration).
"""

from __future__ import annotations

from dataclasses import dataclass

from uav_corridor.common.camera_model import CameraModel
from uav_corridor.util.config import param


@dataclass(frozen=True)
class FallbackCamera:
    """Pinhole intrinsics used when no CameraInfo arrives (defaults: config/camera.yaml)."""

    fx: float = param(200.0, "focal length along u", min=1e-3, max=1e6, unit="px")
    fy: float = param(200.0, "focal length along v", min=1e-3, max=1e6, unit="px")
    cx: float = param(159.5, "principal point u", min=-1e6, max=1e6, unit="px")
    cy: float = param(119.5, "principal point v", min=-1e6, max=1e6, unit="px")
    width: int = param(320, "image width of these intrinsics", min=1, max=16384, unit="px")
    height: int = param(240, "image height of these intrinsics", min=1, max=16384, unit="px")

    def model(self) -> CameraModel:
        return CameraModel(self.fx, self.fy, self.cx, self.cy, self.width, self.height)


class CameraModelTracker:
    """The model for each image: newest CameraInfo, else (after `wait_s`) the fallback."""

    def __init__(self, fallback: CameraModel, wait_s: float = 0.0) -> None:
        self.fallback = fallback
        self.wait_s = wait_s
        self._from_info: CameraModel | None = None
        self._first_image_s: float | None = None

    @property
    def source(self) -> str:
        return "camera_info" if self._from_info is not None else "parameters"

    def update(self, model: CameraModel) -> bool:
        """A new CameraInfo model; True when it differs from the one in use."""
        changed = model != self._from_info
        self._from_info = model
        return changed

    def current(self) -> CameraModel:
        """The newest CameraInfo model, else the fallback (no waiting, no scaling)."""
        return self._from_info if self._from_info is not None else self.fallback

    def model_for(self, width: int, height: int, now_s: float) -> CameraModel | None:
        """The model of a width x height image, or None while still waiting for CameraInfo."""
        model = self._from_info
        if model is None:
            if self._first_image_s is None or now_s < self._first_image_s:  # or clock reset
                self._first_image_s = now_s
            if now_s - self._first_image_s < self.wait_s:
                return None
            model = self.fallback
        if (model.width, model.height) != (width, height):
            return model.scaled(width, height)
        return model
