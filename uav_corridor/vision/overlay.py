"""Draw an estimate on its image: segments by the axis they support, the VPs, the principal
lines, the offsets (or the reason) and the histogram class counts (for `uav-corridor estimate
--overlay` and the vanishing_point_node's debug image)."""

from __future__ import annotations

import math

import cv2
import numpy as np

from uav_corridor.common.camera_model import CameraModel
from uav_corridor.vision.types import CorridorResult, RotationResult, SegmentClass

#: BGR colour per supported axis (ahead, left, up) and for outliers
AXIS_COLOURS = ((0, 0, 255), (0, 200, 0), (255, 128, 0))
OUTLIER_COLOUR = (160, 160, 160)
LINE_COLOUR = (0, 230, 255)


def draw(image: np.ndarray, result: CorridorResult | RotationResult, camera: CameraModel,
         scale: int = 0) -> np.ndarray:
    """A BGR copy of `image` (scaled up `scale` times; 0 = to at least 640 px wide) with the
    estimate drawn on it. Pixels are undistorted ones, drawn on the raw image."""
    if scale <= 0:
        scale = max(1, math.ceil(640 / image.shape[1]))
    out = image if image.ndim == 3 else cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    out = cv2.resize(out, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST)
    out = (out.astype(np.float32) * 0.6).astype(np.uint8)

    def pt(u: float, v: float) -> tuple[int, int]:
        return round((u + 0.5) * scale - 0.5), round((v + 0.5) * scale - 0.5)

    for seg, axis in zip(result.segments, result.support, strict=True):
        colour = AXIS_COLOURS[axis] if axis >= 0 else OUTLIER_COLOUR
        cv2.line(out, pt(seg[0], seg[1]), pt(seg[2], seg[3]), colour, 1, cv2.LINE_AA)
    for line in getattr(result, "principal_lines", ()):
        if line is not None:
            (u0, v0), (u1, v1) = line.points_px
            cv2.line(out, pt(u0, v0), pt(u1, v1), LINE_COLOUR, 2, cv2.LINE_AA)
    if result.rotation is not None:
        for axis in range(3):
            d = result.rotation[:, axis]
            if abs(d[2]) > 1e-6:
                u, v = camera.fx * d[0] / d[2] + camera.cx, camera.fy * d[1] / d[2] + camera.cy
                if abs(u) < 1e5 and abs(v) < 1e5:
                    cv2.circle(out, pt(u, v), 6, AXIS_COLOURS[axis], 2, cv2.LINE_AA)
    text = "ok" if result.ok else result.failure
    lateral = getattr(result, "lateral", None)
    if lateral is not None:
        text = f"y_r {lateral:+.3f}  z_r {result.vertical:+.3f}"
    cv2.putText(out, text[:70], (8, 22), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (255, 255, 255), 1,
                cv2.LINE_AA)
    counts = np.bincount(np.asarray(result.labels, np.intp), minlength=3)
    legend = (f"classes V{counts[SegmentClass.VERTICAL]} H{counts[SegmentClass.HORIZONTAL]} "
              f"D{counts[SegmentClass.DIAGONAL]}; axis: red ahead, green left, blue up")
    cv2.putText(out, legend, (8, out.shape[0] - 8), cv2.FONT_HERSHEY_SIMPLEX, 0.4,
                (255, 255, 255), 1, cv2.LINE_AA)
    return out
