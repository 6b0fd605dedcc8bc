"""Pinhole camera model with optional lens distortion, and the ROS camera_info YAML format.

Pixel coordinates are 0-based (u right, v down); the camera optical frame is x right, y down,
z forward.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

DISTORTION_MODELS = ("plumb_bob", "rational_polynomial", "equidistant")
#: coefficient counts OpenCV accepts per model (0: no lens model)
DISTORTION_LENGTHS = {"plumb_bob": (0, 4, 5, 8, 12, 14),
                      "rational_polynomial": (0, 4, 5, 8, 12, 14), "equidistant": (0, 4)}


class CameraInfoError(ValueError):
    """A camera_info file or message that cannot describe a camera."""


@dataclass(frozen=True)
class CameraModel:
    """Intrinsics (pixels) and image size; `distortion` in the OpenCV order of its model."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int
    distortion: tuple[float, ...] = field(default=())
    distortion_model: str = "plumb_bob"
    name: str = "camera"

    def __post_init__(self) -> None:
        for key in ("fx", "fy", "cx", "cy"):
            value = getattr(self, key)
            if not isinstance(value, (int, float, np.floating, np.integer)) or \
                    not math.isfinite(value):
                raise ValueError(f"camera {key} must be a finite number, got {value!r}")
        if self.fx <= 0 or self.fy <= 0:
            raise ValueError(f"focal lengths must be positive, got fx={self.fx}, fy={self.fy}")
        for key in ("width", "height"):
            value = getattr(self, key)
            if isinstance(value, (bool, np.bool_)) or not isinstance(
                    value, (int, np.integer, float, np.floating)) or \
                    not math.isfinite(value) or value != int(value):
                raise ValueError(f"image {key} must be an integer, got {value!r}")
        if int(self.width) <= 0 or int(self.height) <= 0:
            raise ValueError(f"image size must be positive, got {self.width}x{self.height}")
        if self.distortion_model not in DISTORTION_MODELS:
            raise ValueError(f"unsupported distortion model {self.distortion_model!r}")
        if not all(math.isfinite(float(d)) for d in self.distortion):
            raise ValueError("distortion coefficients must be finite")
        lengths = DISTORTION_LENGTHS[self.distortion_model]
        if len(self.distortion) not in lengths:
            raise ValueError(f"{self.distortion_model} distortion needs "
                             f"{' or '.join(map(str, lengths[1:]))} coefficients, got "
                             f"{len(self.distortion)}")
        object.__setattr__(self, "distortion", tuple(float(d) for d in self.distortion))
        object.__setattr__(self, "width", int(self.width))
        object.__setattr__(self, "height", int(self.height))

    @property
    def K(self) -> np.ndarray:  # noqa: N802 - the standard name of the intrinsic matrix
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def has_distortion(self) -> bool:
        return any(d != 0.0 for d in self.distortion)

    @classmethod
    def from_fov(cls, width: int, height: int, hfov_rad: float) -> CameraModel:
        """An ideal camera with square pixels and the principal point at the image centre."""
        f = 0.5 * width / math.tan(0.5 * hfov_rad)
        return cls(f, f, (width - 1) / 2.0, (height - 1) / 2.0, width, height)

    def scaled(self, width: int, height: int) -> CameraModel:
        """The same camera for an image resized to width x height."""
        sx, sy = width / self.width, height / self.height
        return CameraModel(self.fx * sx, self.fy * sy, (self.cx + 0.5) * sx - 0.5,
                           (self.cy + 0.5) * sy - 0.5, width, height, self.distortion,
                           self.distortion_model, self.name)

    def project(self, points_c: np.ndarray) -> np.ndarray:
        """Project Nx3 points in the optical frame to Nx2 pixels (no distortion)."""
        pts = np.asarray(points_c, float).reshape(-1, 3)
        z = pts[:, 2]
        return np.column_stack((self.fx * pts[:, 0] / z + self.cx,
                                self.fy * pts[:, 1] / z + self.cy))

    def normalise(self, pixels: np.ndarray) -> np.ndarray:
        """Nx2 undistorted pixels -> Nx2 points on the z = 1 plane of the optical frame."""
        pts = np.asarray(pixels, float).reshape(-1, 2)
        return np.column_stack(((pts[:, 0] - self.cx) / self.fx, (pts[:, 1] - self.cy) / self.fy))

    def denormalise(self, points: np.ndarray) -> np.ndarray:
        """Nx2 points on the z = 1 plane of the optical frame -> Nx2 undistorted pixels."""
        pts = np.asarray(points, float).reshape(-1, 2)
        return np.column_stack((pts[:, 0] * self.fx + self.cx, pts[:, 1] * self.fy + self.cy))

    def undistort_pixels(self, pixels: np.ndarray) -> np.ndarray:
        """Nx2 distorted pixels -> Nx2 ideal (undistorted) pixels with the same K."""
        pts = np.asarray(pixels, float).reshape(-1, 2)
        if not self.has_distortion or len(pts) == 0:
            return pts.copy()
        import cv2

        src = pts.reshape(-1, 1, 2)
        dist = np.asarray(self.distortion, float)
        if self.distortion_model == "equidistant":
            out = cv2.fisheye.undistortPoints(src, self.K, dist, P=self.K)
        else:
            out = cv2.undistortPoints(src, self.K, dist, P=self.K)
        return out.reshape(-1, 2)

    # --- ROS camera_info YAML (camera_calibration_parsers format) ---------------------------

    def to_camera_info_dict(self) -> dict[str, Any]:
        k = self.K
        p = np.hstack((k, np.zeros((3, 1))))
        return {
            "image_width": self.width,
            "image_height": self.height,
            "camera_name": self.name,
            "camera_matrix": {"rows": 3, "cols": 3, "data": k.ravel().tolist()},
            "distortion_model": self.distortion_model,
            "distortion_coefficients": {"rows": 1, "cols": len(self.distortion),
                                        "data": list(self.distortion)},
            "rectification_matrix": {"rows": 3, "cols": 3,
                                     "data": np.eye(3).ravel().tolist()},
            "projection_matrix": {"rows": 3, "cols": 4, "data": p.ravel().tolist()},
        }

    @classmethod
    def from_camera_info_dict(cls, data: Any) -> CameraModel:
        if not isinstance(data, dict):
            raise CameraInfoError("camera_info YAML must be a mapping")
        try:
            k = _matrix(data, "camera_matrix", 9)
            width, height = data["image_width"], data["image_height"]
            dist_entry = data.get("distortion_coefficients") or {"data": []}
            if not isinstance(dist_entry, dict):
                raise ValueError("distortion_coefficients must be a mapping with 'data'")
            dist = tuple(float(d) for d in (dist_entry.get("data") or []))
            model = str(data.get("distortion_model") or "plumb_bob")
            name = str(data.get("camera_name") or "camera")
        except (KeyError, TypeError, ValueError, OverflowError) as exc:
            raise CameraInfoError(f"invalid camera_info: {exc}") from None
        if k[1] != 0.0 or k[3] != 0.0:
            raise CameraInfoError("camera_matrix must have zero skew and K[1,0] = 0")
        try:
            return cls(k[0], k[4], k[2], k[5], width, height, dist, model, name)
        except (ValueError, OverflowError) as exc:
            raise CameraInfoError(f"invalid camera_info: {exc}") from None

    @classmethod
    def load(cls, url_or_path: str | Path) -> CameraModel:
        """Load a camera_info YAML from a plain path or a `file://` URL."""
        text = str(url_or_path)
        if text.startswith("file://"):
            text = text[len("file://"):]
        elif "://" in text:
            raise CameraInfoError(f"unsupported camera_info URL scheme: {text}")
        path = Path(text).expanduser()
        try:
            data = yaml.safe_load(path.read_text(encoding="utf-8"))
        except OSError as exc:
            raise CameraInfoError(f"cannot read camera_info {path}: {exc.strerror}") from None
        except UnicodeDecodeError:
            raise CameraInfoError(f"camera_info {path} is not UTF-8 text") from None
        except RecursionError:
            raise CameraInfoError(f"camera_info {path} is nested too deeply") from None
        except yaml.YAMLError as exc:
            raise CameraInfoError(f"camera_info {path} is not valid YAML: {exc}") from None
        return cls.from_camera_info_dict(data)

    def save(self, path: str | Path) -> None:
        Path(path).write_text(yaml.safe_dump(self.to_camera_info_dict(), sort_keys=False,
                                             default_flow_style=None))


def _matrix(data: dict[str, Any], key: str, size: int) -> list[float]:
    values = [float(v) for v in data[key]["data"]]
    if len(values) != size:
        raise ValueError(f"{key} must have {size} values, got {len(values)}")
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f"{key} has non-finite values")
    return values
