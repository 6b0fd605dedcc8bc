"""Per-frame processing of camera_node: rectification, resize and colour conversion.

The camera model (from the camera_info file) describes the camera at its calibrated size. A
frame of another size gets the model scaled to its size first. Rectification and resize are
one `cv2.remap` with maps from `cv2.initUndistortRectifyMap` (or its fisheye version), built
once per input size; resize alone is `cv2.resize` (INTER_AREA). `camera_out` is the model of
the published image: the scaled K, and zero distortion when rectified.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from uav_corridor.common.camera_model import CameraModel
from uav_corridor.util.config import param

ENCODINGS = ("bgr8", "mono8")


class FrameFormatError(ValueError):
    """A frame the processor cannot handle (empty, wrong dtype or channel count)."""


@dataclass(frozen=True)
class ProcessingOptions:
    """Output size (0, 0 = the input size), rectification and the published encoding."""

    width: int = param(0, "published image width (0 with height 0: the source's size)",
                       min=0, max=16384, unit="px")
    height: int = param(0, "published image height (0 with width 0: the source's size)",
                        min=0, max=16384, unit="px")
    rectify: bool = param(False, "undistort with the camera_info distortion (the published "
                                 "CameraInfo then has zero distortion)")
    encoding: str = param("bgr8", "published image encoding", choices=ENCODINGS)

    def __post_init__(self) -> None:
        if self.encoding not in ENCODINGS:
            raise ValueError(f"encoding must be one of {ENCODINGS}, got {self.encoding!r}")
        if (self.width == 0) != (self.height == 0) or self.width < 0 or self.height < 0:
            raise ValueError(f"resize needs both width and height > 0 (or both 0), got "
                             f"{self.width}x{self.height}")


@dataclass(frozen=True)
class _Plan:
    """What to do with frames of one input size."""

    camera_out: CameraModel
    maps: tuple[np.ndarray, np.ndarray] | None
    resize_to: tuple[int, int] | None


class ImageProcessor:
    """BGR (or grey) frames of any size -> the published image, plus its camera model."""

    def __init__(self, camera: CameraModel, options: ProcessingOptions | None = None) -> None:
        self.camera = camera
        self.options = options or ProcessingOptions()
        self._plans: dict[tuple[int, int], _Plan] = {}

    def camera_for(self, width: int, height: int) -> CameraModel:
        """The model of the image published for an input frame of width x height."""
        return self._plan(width, height).camera_out

    def scales_camera(self, width: int, height: int) -> bool:
        """Whether frames of this size do not match the camera_info size."""
        return (width, height) != (self.camera.width, self.camera.height)

    def apply(self, frame: np.ndarray) -> tuple[np.ndarray, CameraModel]:
        """The processed image (HxWx3 for bgr8, HxW for mono8) and its camera model."""
        frame = np.asarray(frame)
        if frame.dtype != np.uint8 or frame.ndim not in (2, 3) or frame.size == 0:
            raise FrameFormatError(f"expected a non-empty uint8 image, got {frame.shape} "
                                   f"{frame.dtype}")
        if frame.ndim == 3 and frame.shape[2] not in (1, 3, 4):
            raise FrameFormatError(f"expected 1, 3 or 4 channels, got {frame.shape[2]}")
        plan = self._plan(frame.shape[1], frame.shape[0])
        image = self._convert(frame)
        if plan.maps is not None:
            image = cv2.remap(image, plan.maps[0], plan.maps[1], cv2.INTER_LINEAR)
        elif plan.resize_to is not None:
            image = cv2.resize(image, plan.resize_to, interpolation=cv2.INTER_AREA)
        return image, plan.camera_out

    def _convert(self, frame: np.ndarray) -> np.ndarray:
        channels = 1 if frame.ndim == 2 else frame.shape[2]
        if self.options.encoding == "mono8":
            codes = {1: None, 3: cv2.COLOR_BGR2GRAY, 4: cv2.COLOR_BGRA2GRAY}
        else:
            codes = {1: cv2.COLOR_GRAY2BGR, 3: None, 4: cv2.COLOR_BGRA2BGR}
        code = codes[channels]
        if code is None:
            return frame.reshape(frame.shape[0], frame.shape[1]) if channels == 1 else frame
        return cv2.cvtColor(frame, code)

    def _plan(self, width: int, height: int) -> _Plan:
        plan = self._plans.get((width, height))
        if plan is None:
            plan = self._plans[(width, height)] = self._make_plan(width, height)
        return plan

    def _make_plan(self, width: int, height: int) -> _Plan:
        cam_in = self.camera if not self.scales_camera(width, height) else \
            self.camera.scaled(width, height)
        opts = self.options
        out_size = (opts.width, opts.height) if opts.width else (width, height)
        cam_out = cam_in if out_size == (width, height) else cam_in.scaled(*out_size)
        if opts.rectify and cam_in.has_distortion:
            return _Plan(_undistorted(cam_out), _rectify_maps(cam_in, cam_out), None)
        if opts.rectify:
            cam_out = _undistorted(cam_out)
        resize = out_size if out_size != (width, height) else None
        return _Plan(cam_out, None, resize)


def _undistorted(camera: CameraModel) -> CameraModel:
    return CameraModel(camera.fx, camera.fy, camera.cx, camera.cy, camera.width, camera.height,
                       (0.0,) * 5, "plumb_bob", camera.name)


def _rectify_maps(cam_in: CameraModel, cam_out: CameraModel) -> tuple[np.ndarray, np.ndarray]:
    """Maps from output (rectified, resized) pixels to input (distorted) pixels."""
    dist = np.asarray(cam_in.distortion, float)
    size = (cam_out.width, cam_out.height)
    if cam_in.distortion_model == "equidistant":
        return cv2.fisheye.initUndistortRectifyMap(cam_in.K, dist, np.eye(3), cam_out.K, size,
                                                   cv2.CV_16SC2)
    return cv2.initUndistortRectifyMap(cam_in.K, dist, None, cam_out.K, size, cv2.CV_16SC2)
