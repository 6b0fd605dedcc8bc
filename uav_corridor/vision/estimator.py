"""`CorridorEstimator`: the whole single-image pipeline, and its two stages.

    estimate_rotation(image) -> RotationResult    segments, classes, VPs, R_c_from_k
    estimate_pose(segments, labels, vp, R) -> CorridorResult    principal lines, y_r, z_r
    estimate(image) = the two composed

The split matches the ROS graph (vanishing_point_node, corridor_pose_node): the second stage
needs only the undistorted pixel segments, their labels, the finite VP and the rotation.
Wrong argument types raise ValueError subclasses; an image without a corridor gives a result
with ok=False and the reason.
"""

from __future__ import annotations

import math
import time

import cv2
import numpy as np

from uav_corridor.common.camera_model import CameraModel
from uav_corridor.util.config import check_ranges
from uav_corridor.vision import principal
from uav_corridor.vision.classify import classify_orientations
from uav_corridor.vision.params import EstimatorParams
from uav_corridor.vision.segments import MIN_IMAGE_SIDE_PX, SegmentDetector, to_gray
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
    SegmentSet,
)
from uav_corridor.vision.vanishing import (
    ManhattanSearch,
    axis_statistics,
    plane_normals,
)

_NAN3 = (math.nan, math.nan, math.nan)
_EMPTY = np.zeros((0, 4))
#: numerical failures a degenerate image could provoke deep inside; reported as ok=False
_NUMERICAL = (np.linalg.LinAlgError, FloatingPointError, ZeroDivisionError, cv2.error)


class CorridorEstimator:
    """Corridor pose from one image for one camera; not thread-safe (one per thread)."""

    def __init__(self, camera: CameraModel, params: EstimatorParams | None = None) -> None:
        if not isinstance(camera, CameraModel):
            raise TypeError(f"camera must be a CameraModel, got {type(camera).__name__}")
        self.camera = camera
        self.params = EstimatorParams() if params is None else params
        check_ranges(self.params)
        self.detector = SegmentDetector(self.params.segments)
        self.search = ManhattanSearch(self.params.ransac)
        self._distorted = camera.has_distortion
        self._offset = np.array([camera.cx, camera.cy, camera.cx, camera.cy])
        self._inv_focal = 1.0 / np.array([camera.fx, camera.fy, camera.fx, camera.fy])
        p = self.params
        #: the known corridor aspect (height / width) when both sizes are given
        self._aspect = p.corridor_height_m / p.corridor_width_m \
            if p.corridor_width_m > 0 and p.corridor_height_m > 0 else None
        #: edges a pose needs: 3 (4 to also check them), one fewer with the known aspect
        self._min_lines = p.principal_lines.min_quadrants - (self._aspect is not None)

    # --- stage 1 ----------------------------------------------------------------------------

    def estimate_rotation(self, image: np.ndarray) -> RotationResult:
        """Segments, their classes, the Manhattan frame (R_c_from_k) and the finite VP."""
        return self._rotation_stage(image)[0]

    def _rotation_stage(self, image: np.ndarray
                        ) -> tuple[RotationResult, np.ndarray | None, np.ndarray | None]:
        """The rotation result and the segments' normalised end points and plane normals."""
        t0 = time.perf_counter()
        gray = to_gray(image)
        height, width = gray.shape
        cam = self.camera
        if (width, height) != (cam.width, cam.height):
            raise InvalidImageError(f"image is {width}x{height} but the camera model is "
                                    f"{cam.width}x{cam.height} (use CameraModel.scaled)")
        timings: dict[str, float] = {}
        if min(width, height) < MIN_IMAGE_SIDE_PX:
            return _rotation_failure(FailureReason.IMAGE_TOO_SMALL,
                                     f"{width}x{height}, min side {MIN_IMAGE_SIDE_PX} px",
                                     _EMPTY, timings, t0), None, None
        try:
            lines = self.detector.detect(gray)
            t1 = time.perf_counter()
            timings["detect"] = 1e3 * (t1 - t0)
            if self._distorted:
                lines = cam.undistort_pixels(lines.reshape(-1, 2)).reshape(-1, 4)
            if len(lines) < self.params.min_segments:
                return _rotation_failure(FailureReason.TOO_FEW_SEGMENTS,
                                         f"{len(lines)} < {self.params.min_segments}", lines,
                                         timings, t0), None, None
            d = lines[:, 2:] - lines[:, :2]
            length = np.sqrt(d[:, 0] ** 2 + d[:, 1] ** 2)
            labels, _ = classify_orientations(np.arctan2(d[:, 1], d[:, 0]) % math.pi, length,
                                              self.params.classify)
            t2 = time.perf_counter()
            timings["classify"] = 1e3 * (t2 - t1)
            normalised = self._normalised(lines)
            normals = plane_normals(normalised)
            fit = self.search.fit(normals, length, labels)
            timings["vanishing_points"] = 1e3 * (time.perf_counter() - t2)
        except _NUMERICAL as exc:
            return _rotation_failure(FailureReason.NUMERICAL_FAILURE, str(exc), _EMPTY, timings,
                                     t0), None, None
        vp = self._vanishing_point(fit.rotation) if fit.rotation is not None and \
            fit.reason is None else None
        timings["total"] = 1e3 * (time.perf_counter() - t0)
        result = RotationResult(ok=fit.reason is None, reason=fit.reason, detail=fit.detail,
                                segments=lines,
                                labels=labels, support=fit.support, rotation=fit.rotation,
                                vanishing_point=vp, inliers=fit.inliers,
                                residuals_rad=fit.residuals_rad, timings_ms=timings)
        return result, normalised, normals

    # --- stage 2 ----------------------------------------------------------------------------

    def estimate_pose(self, segments: SegmentSet, vanishing_point: tuple[float, float] | None,
                      rotation: np.ndarray | None, prior: OffsetPrior | None = None
                      ) -> CorridorResult:
        """Principal lines and y_r, z_r from stage 1's outputs (undistorted pixels).

        `segments` carries the corridor axis each segment supports, as stage 1 found it, so
        nothing of stage 1 is redone. `vanishing_point` None (no finite VP) or `rotation`
        None give ok=False; the rotation, not the VP, fixes the geometry (the VP is the
        projection of its first column). `prior` (optional, `vision.tracking`) gates the
        cross-section hypotheses around a predicted offset.
        """
        t0 = time.perf_counter()
        lines, labels, support = _check_segments(segments)
        base = {"rotation": rotation, "vanishing_point": vanishing_point,
                "segments": lines, "labels": labels}
        if rotation is None or vanishing_point is None:
            reason = FailureReason.NO_FINITE_VP if rotation is not None else \
                FailureReason.NO_ROTATION
            return _pose_failure(reason, "", base, t0)
        rotation = _check_rotation(rotation)
        normalised = self._normalised(lines)
        normals = plane_normals(normalised)
        supported = support >= 0
        axis = np.where(supported, support, 0)
        resid = np.abs(np.einsum("ij,ji->i", normals, rotation[:, axis]))
        inliers, residuals = axis_statistics(axis, resid, supported)
        base |= {"support": support, "inliers": inliers, "residuals_rad": residuals}
        return self._pose_stage(normalised, normals, base, {}, t0, prior)

    def _pose_stage(self, normalised: np.ndarray, normals: np.ndarray, base: dict,
                    timings: dict[str, float], t_start: float,
                    prior: OffsetPrior | None = None) -> CorridorResult:
        """Principal lines and offsets; `base` holds the result fields known already,
        `t_start` is when the call began (for the total time)."""
        t0 = time.perf_counter()
        rotation, support = base["rotation"], base["support"]
        try:
            ahead, lateral, vertical = self.pose_inputs(normalised, normals, rotation, support)
            fit = principal.fit_quadrants(
                ahead, rotation, self.params.principal_lines, lateral=lateral,
                vertical=vertical, pixel=1.0 / self.camera.fx,
                aspect=self._aspect, prior=prior, section=self.params.cross_section,
                min_lines=self._min_lines)
            t1 = time.perf_counter()
            timings["principal_lines"] = 1e3 * (t1 - t0)
        except _NUMERICAL as exc:
            return _pose_failure(FailureReason.NUMERICAL_FAILURE, str(exc), base, t_start,
                                 timings)
        lines = self._principal_lines(fit, rotation)
        base["principal_lines"] = lines
        base["hypotheses"] = tuple((h.lateral, h.vertical, h.score) for h in fit.hypotheses)
        p = self.params
        if fit.lateral is None or fit.vertical is None or \
                sum(line is not None for line in lines) < self._min_lines:
            reason = fit.reason or FailureReason.NO_PRINCIPAL_LINE
            detail = fit.detail
            if reason is FailureReason.NO_PRINCIPAL_LINE:
                detail = "quadrant(s) " + ", ".join(
                    Quadrant(q).name.lower() for q in range(4) if lines[q] is None)
            return _pose_failure(reason, detail, base | {"confidence": fit.confidence},
                                 t_start, timings)
        timings["pose"] = 1e3 * (time.perf_counter() - t1)
        timings["total"] = 1e3 * (time.perf_counter() - t_start)
        return CorridorResult(
            ok=True, reason=None, detail="", lateral=fit.lateral, vertical=fit.vertical,
            y_m=fit.lateral * p.corridor_width_m / 2 if p.corridor_width_m > 0 else None,
            z_m=fit.vertical * p.corridor_height_m / 2 if p.corridor_height_m > 0 else None,
            pose_residual=fit.residual, timings_ms=timings, confidence=fit.confidence,
            margin=fit.margin, aspect=fit.aspect, score=fit.score, **base)

    # --- the whole pipeline -----------------------------------------------------------------

    def estimate(self, image: np.ndarray, prior: OffsetPrior | None = None
                 ) -> CorridorResult:
        """Corridor pose from one HxW or HxWx3 (BGR) uint8 image of this camera: the two
        stages composed (stage 2 reuses stage 1's normals and segment support); `prior` as
        in `estimate_pose`."""
        t0 = time.perf_counter()
        first, normalised, normals = self._rotation_stage(image)
        base = {"rotation": first.rotation, "vanishing_point": first.vanishing_point,
                "segments": first.segments, "labels": first.labels, "support": first.support,
                "inliers": first.inliers, "residuals_rad": first.residuals_rad}
        timings = {k: v for k, v in first.timings_ms.items() if k != "total"}
        if not first.ok or normals is None:
            return _pose_failure(first.reason or FailureReason.NO_ROTATION, first.detail, base,
                                 t0, timings)
        return self._pose_stage(normalised, normals, base, timings, t0, prior)

    # --- helpers ----------------------------------------------------------------------------

    def pose_inputs(self, normalised: np.ndarray, normals: np.ndarray, rotation: np.ndarray,
                    support: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The normalised segments the principal lines use: along the corridor, and the
        lateral and vertical ones used as evidence; each must fit its axis and clearly no
        other (a segment on the image line joining two VPs fits both: a door edge right
        below the VP is no corner)."""
        pl = self.params.principal_lines
        counts = self.search.supported_axes(normals, rotation, margin=pl.ambiguity_margin)
        clear = counts == 1
        return (normalised[(support == Axis.AHEAD) & clear],
                normalised[(support == Axis.LEFT) & clear],
                normalised[(support == Axis.UP) & clear])

    def _normalised(self, lines: np.ndarray) -> np.ndarray:
        """(N, 4) undistorted pixel end points -> points on the z = 1 plane."""
        return (lines - self._offset) * self._inv_focal

    def _vanishing_point(self, rotation: np.ndarray) -> tuple[float, float]:
        ahead = rotation[:, 0]
        cam = self.camera
        return (float(cam.fx * ahead[0] / ahead[2] + cam.cx),
                float(cam.fy * ahead[1] / ahead[2] + cam.cy))

    def _principal_lines(self, fit: principal.QuadrantFit,
                         rotation: np.ndarray) -> tuple[PrincipalLine | None, ...]:
        """PrincipalLine per quadrant: the VP and where the edge leaves the image."""
        cam = self.camera
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = rotation.tolist()
        vp = (cam.fx * r00 / r20 + cam.cx, cam.fy * r10 / r20 + cam.cy)
        out: list[PrincipalLine | None] = []
        for q in Quadrant:
            angle = fit.angle_rad[q]
            if not math.isfinite(angle):
                out.append(None)
                continue
            su, sv = principal.QUADRANT_SIGNS[q]
            a, b = su * math.cos(angle), sv * math.sin(angle)
            # the de-rotated point (a, b) is the corridor-frame ray (1, -a, -b)
            x, y, z = r00 - a * r01 - b * r02, r10 - a * r11 - b * r12, r20 - a * r21 - b * r22
            through = (cam.fx * x / z + cam.cx, cam.fy * y / z + cam.cy) if z > 1e-9 else vp
            end = _exit_point(vp, through, cam.width, cam.height)
            out.append(PrincipalLine(q, float(angle), fit.n_segments[q], fit.weight[q],
                                     ((float(vp[0]), float(vp[1])), end)))
        return tuple(out)


def _exit_point(start: tuple[float, float], through: tuple[float, float], width: int,
                height: int) -> tuple[float, float]:
    """Where the ray from `start` through `through` leaves the image (or `through` itself
    when `start` is outside the image)."""
    du, dv = through[0] - start[0], through[1] - start[1]
    inside = 0 <= start[0] <= width - 1 and 0 <= start[1] <= height - 1
    if not inside or (du == 0 and dv == 0):
        return float(through[0]), float(through[1])
    ts = []
    if du:
        ts.append(((width - 1 if du > 0 else 0) - start[0]) / du)
    if dv:
        ts.append(((height - 1 if dv > 0 else 0) - start[1]) / dv)
    t = min(ts)
    return float(start[0] + t * du), float(start[1] + t * dv)


def _check_segments(segments: SegmentSet) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if not isinstance(segments, SegmentSet):
        raise InvalidSegmentsError(f"segments must be a SegmentSet, got "
                                   f"{type(segments).__name__}")
    seg = np.asarray(segments.lines_px, dtype=np.float64).reshape(-1, 4)
    if not np.isfinite(seg).all():
        raise InvalidSegmentsError("segments contain non-finite values")
    lab, sup = np.asarray(segments.labels), np.asarray(segments.support)
    for name, values, low, high in (("labels", lab, 0, 2), ("support", sup, -1, 2)):
        if values.size and not (np.issubdtype(values.dtype, np.integer)
                                and values.min() >= low and values.max() <= high):
            raise InvalidSegmentsError(f"{name} must be integers in {low}..{high}")
    return seg, lab.astype(np.int8), sup.astype(np.int8)


def _check_rotation(rotation: object) -> np.ndarray:
    rot = np.asarray(rotation, dtype=np.float64)
    if rot.shape != (3, 3) or not np.isfinite(rot).all():
        raise InvalidSegmentsError(f"rotation must be a finite 3x3 matrix, got {rot.shape}")
    if np.abs(rot.T @ rot - np.eye(3)).max() > 1e-4 or np.linalg.det(rot) < 0:
        raise InvalidSegmentsError("rotation must be a proper rotation matrix (R^T R = I, "
                                   "det +1)")
    return rot


def _rotation_failure(reason: FailureReason, detail: str, lines: np.ndarray,
                      timings: dict[str, float], t0: float) -> RotationResult:
    timings["total"] = 1e3 * (time.perf_counter() - t0)
    n = len(lines)
    return RotationResult(ok=False, reason=reason, detail=detail, segments=lines,
                          labels=np.full(n, 2, np.int8), support=np.full(n, -1, np.int8),
                          rotation=None, vanishing_point=None, inliers=(0, 0, 0),
                          residuals_rad=_NAN3, timings_ms=timings)


def _pose_failure(reason: FailureReason, detail: str, base: dict, t0: float | None,
                  timings: dict[str, float] | None = None) -> CorridorResult:
    timings = dict(timings or {})
    if t0 is not None:
        timings["total"] = 1e3 * (time.perf_counter() - t0)
    n = len(base["segments"])
    fields = {"support": np.full(n, -1, np.int8), "inliers": (0, 0, 0),
              "residuals_rad": _NAN3, "principal_lines": (None, None, None, None)} | base
    return CorridorResult(ok=False, reason=reason, detail=detail, lateral=None, vertical=None,
                          y_m=None, z_m=None, pose_residual=None, timings_ms=timings, **fields)
