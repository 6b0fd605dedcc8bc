"""Visual odometry along the corridor: how far the camera moved, metric from the corridor.

Corners on the walls, floor and ceiling (Shi-Tomasi good features) are tracked from frame
to frame with OpenCV's pyramidal Lucas-Kanade (checked forward and backward). In a
keyframe, each feature's ray is back-projected onto the corridor plane it meets first
(`corridor_planes.back_project`: the plane, and the point on it, follow from the keyframe's
rotation R_c_from_k, the camera's lateral and vertical position y, z and the corridor's
known width and height): the features become 3-D points of the corridor, in metres. In each
later frame the camera's pose relative to those points is solved from their tracked pixels
(`cv2.solvePnPRansac` from the vision's rotation and offsets, refined by Levenberg-Marquardt
on the inliers): its x is the distance travelled along the corridor since the keyframe,
with an error from the tracks alone (the frame's own vision rotation, noisier, only starts
the solver). A new keyframe (every `keyframe_distance_m`, or when too few features are
left) takes its geometry from the solved pose blended with the vision's
(`keyframe_blend`), and ranges the features again. Derivation, error model and figures:
docs/visual_odometry.md. No stereo, no IMU: the scale is the corridor's.

Frames: camera optical (x right, y down, z forward), corridor k (x ahead, y left, z up).
Pixels are those of the camera model (distorted if it has a lens model; the tracks are
undistorted before back-projection).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from uav_corridor.common.camera_model import CameraModel
from uav_corridor.vision.corridor_planes import (  # noqa: F401 - re-exported
    PLANE_NAMES,
    BackProjection,
    back_project,
    depth_std_m,
)
from uav_corridor.vision.odometry_types import (  # noqa: F401 - re-exported
    FrameGeometry,
    OdometryError,
    OdometryFailure,
    OdometryParams,
    OdometryStep,
    TrackerParams,
)


@dataclass(frozen=True)
class _Pose:
    """A solved camera pose in the corridor frame (x relative to the keyframe's camera)."""

    rotation_c_from_k: np.ndarray
    centre_m: np.ndarray  # (3,)
    std_x_m: float
    inliers: int


class CorridorOdometry:
    """Feed grey frames with their geometry in stamp order (`process`); each returns an
    `OdometryStep`. Not thread-safe.

    Displacements are measured from a keyframe, not from the previous frame: a point moves
    a fraction of a pixel between two frames, and an unsmoothed renderer (or a real
    sensor's quantisation) moves its image in whole pixels, so frame-to-frame steps are
    biased towards zero; from a keyframe up to `keyframe_distance_m` away the error is that
    of the tracks over the whole baseline, and it does not accumulate until the next
    keyframe. Features are tracked frame to frame (Lucas-Kanade needs small steps).
    """

    def __init__(self, camera: CameraModel, width_m: float, height_m: float,
                 params: OdometryParams | None = None) -> None:
        if not (width_m > 0 and height_m > 0):
            raise OdometryError("the corridor's width and height must be positive")
        self.camera = camera
        self.half_width_m, self.half_height_m = width_m / 2, height_m / 2
        self.params = params or OdometryParams()
        self.travelled_m = 0.0
        self.drift_var_m2 = 0.0
        self.keyframes = 0
        self._since = 0.0
        self._last_yz = (0.0, 0.0)
        self.reset()

    def reset(self) -> None:
        """Forget the tracks (the next frame starts a new chain; `travelled_m` is kept)."""
        self._image: np.ndarray | None = None
        self._stamp_s: float | None = None
        self._pts = np.zeros((0, 2))
        self._kf_points = np.zeros((0, 3))
        self._kf_ok = np.zeros(0, bool)
        self._kf_plane = np.zeros(0, int)
        self._kf_used = 0
        self._used = 0
        self.travelled_m += self._since
        self._since = 0.0  # displacement from the keyframe measured in the last frame

    def process(self, grey: np.ndarray, geometry: FrameGeometry) -> OdometryStep:
        import cv2

        t0 = time.perf_counter()
        image = self._checked(grey)
        geometry.check()
        stamp = geometry.stamp_s
        reason: OdometryFailure | None = None
        if self._image is None:
            reason = OdometryFailure.FIRST_FRAME
        elif self._image.shape != image.shape:
            reason = OdometryFailure.IMAGE_CHANGED
        elif self._stamp_s is not None and not 0 < stamp - self._stamp_s \
                <= self.params.max_interval_s:
            reason = OdometryFailure.GAP
        if reason is not None:
            self.reset()
            if not geometry.has_offsets:
                return self._failed(stamp, OdometryFailure.NO_OFFSETS, t0)
            self._new_keyframe(image, geometry, cv2)
            return self._failed(stamp, reason, t0)
        assert self._image is not None
        keep, end = self._track(self._image, image, cv2)
        self._pts, self._kf_points = end, self._kf_points[keep]
        self._kf_ok, self._kf_plane = self._kf_ok[keep], self._kf_plane[keep]
        t1 = time.perf_counter()
        pose = self._solve(geometry, cv2)
        if pose is None:  # the chain breaks here: start again from this frame
            reason = OdometryFailure.TOO_FEW_TRACKS if self._used < self.params.min_tracks \
                else OdometryFailure.NO_POSE
            used = self._used
            self.reset()
            if geometry.has_offsets:
                self._new_keyframe(image, geometry, cv2)
            return self._failed(stamp, reason, t0, tracks=len(end), used=used)
        since = float(pose.centre_m[0])
        travelled = self.travelled_m + since
        used, per_plane = self._used, self._per_plane
        switch = abs(since) >= self.params.keyframe_distance_m or \
            used < self.params.keyframe_keep * self._kf_used
        keyframe = self.keyframes
        if switch:
            self.travelled_m, self._since = travelled, 0.0
            self.drift_var_m2 += pose.std_x_m ** 2
            self._new_keyframe(image, self._blend(pose, geometry), cv2)
        else:
            self._since = since
            self._image, self._stamp_s = image, stamp
        t2 = time.perf_counter()
        return OdometryStep(stamp, True, None, travelled, since, pose.std_x_m,
                            self.drift_var_m2, True, keyframe, switch, len(end), used,
                            pose.inliers, per_plane,
                            {"track": (t1 - t0) * 1e3, "solve": (t2 - t1) * 1e3,
                             "total": (t2 - t0) * 1e3},
                            float(pose.centre_m[1]), float(pose.centre_m[2]))

    # --- internals ---------------------------------------------------------------------------

    def _failed(self, stamp: float, reason: OdometryFailure, t0: float, **kw: int
                ) -> OdometryStep:
        return OdometryStep(stamp, False, reason, self.travelled_m,
                            drift_var_m2=self.drift_var_m2, keyframe=self.keyframes,
                            new_keyframe=True,
                            timings_ms={"total": (time.perf_counter() - t0) * 1e3}, **kw)

    def _checked(self, grey: np.ndarray) -> np.ndarray:
        image = np.asarray(grey)
        if image.dtype != np.uint8 or image.ndim != 2:
            raise OdometryError(f"need a 2-D uint8 grey image, got {image.dtype} "
                                f"{image.shape}")
        if image.shape != (self.camera.height, self.camera.width):
            raise OdometryError(f"image {image.shape[1]}x{image.shape[0]} does not match the "
                                f"camera's {self.camera.width}x{self.camera.height}")
        return image

    def _track(self, previous: np.ndarray, image: np.ndarray, cv2: Any
               ) -> tuple[np.ndarray, np.ndarray]:
        """The stored features tracked into `image`: (kept mask, their new pixels (K, 2)),
        kept = found forward and backward, back within `max_forward_backward_px`."""
        if len(self._pts) == 0:
            return np.zeros(0, bool), np.zeros((0, 2))
        t = self.params.tracker
        pts = self._pts.astype(np.float32).reshape(-1, 1, 2)
        lk = {"winSize": (t.window_px, t.window_px), "maxLevel": t.pyramid_levels,
              "criteria": (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 20, 0.03)}
        fwd, st1, _ = cv2.calcOpticalFlowPyrLK(previous, image, pts, None, **lk)
        back, st2, _ = cv2.calcOpticalFlowPyrLK(image, previous, fwd, None, **lk)
        fb = np.linalg.norm((back - pts).reshape(-1, 2), axis=1)
        h, w = image.shape
        end = fwd.reshape(-1, 2).astype(float)
        keep = (st1.ravel() == 1) & (st2.ravel() == 1) & (fb <= t.max_forward_backward_px) \
            & (end[:, 0] >= 0) & (end[:, 0] <= w - 1) & (end[:, 1] >= 0) & (end[:, 1] <= h - 1)
        return keep, end[keep]

    def _normalised(self, pixels: np.ndarray) -> np.ndarray:
        return self.camera.normalise(self.camera.undistort_pixels(pixels))

    def _solve(self, g: FrameGeometry, cv2: Any) -> _Pose | None:
        """The camera's pose from the keyframe's points and their tracked pixels, started
        from the vision's rotation and offsets (None: too few tracks, or no pose)."""
        p = self.params
        use = self._kf_ok
        self._used = n = int(use.sum())
        self._per_plane = tuple(int(np.sum(use & (self._kf_plane == k))) for k in range(4))
        if n < p.min_tracks:
            return None
        obj, img = self._kf_points[use], self._normalised(self._pts[use])
        r0 = np.asarray(g.rotation_c_from_k, float)
        rvec0, _ = cv2.Rodrigues(r0)
        y0, z0 = (g.y_m, g.z_m) if g.has_offsets else self._last_yz
        tvec0 = (-r0 @ np.array([self._since, y0, z0])).reshape(3, 1)
        threshold = p.reprojection_px / self.camera.fx
        found, rvec, tvec, inliers = cv2.solvePnPRansac(
            obj, img, np.eye(3), None, rvec0.copy(), tvec0.copy(), useExtrinsicGuess=True,
            iterationsCount=50, reprojectionError=threshold, confidence=0.99,
            flags=cv2.SOLVEPNP_ITERATIVE)
        if not found or inliers is None or len(inliers) < p.min_tracks:
            return None
        inl = inliers.ravel()
        rvec, tvec = cv2.solvePnPRefineLM(obj[inl], img[inl], np.eye(3), None, rvec, tvec)
        rotation, _ = cv2.Rodrigues(rvec)
        change = np.arccos(np.clip((np.trace(rotation @ r0.T) - 1) / 2, -1.0, 1.0))
        if not np.all(np.isfinite(tvec)) or change > p.max_rotation_change_rad:
            return None
        centre = -rotation.T @ tvec.ravel()
        self._last_yz = (float(centre[1]), float(centre[2]))
        return _Pose(rotation, centre, self._std_x(obj[inl], rvec, tvec, cv2), len(inl))

    def _std_x(self, obj: np.ndarray, rvec: np.ndarray, tvec: np.ndarray, cv2: Any) -> float:
        """1-sigma error of the centre's x: sigma^2 (J^T J)^-1 of the reprojection on the
        pose, through x = (-R^T t)_x (differentiated numerically)."""
        _, jac = cv2.projectPoints(obj, rvec, tvec, np.eye(3), None)
        j = jac[:, :6]
        sigma = self.params.pixel_noise_px / self.camera.fx
        try:
            cov = np.linalg.inv(j.T @ j) * sigma * sigma
        except np.linalg.LinAlgError:
            return math.inf

        def centre_x(v: np.ndarray) -> float:
            r, _ = cv2.Rodrigues(v[:3].reshape(3, 1))
            return float((-r.T @ v[3:])[0])

        v0 = np.concatenate([rvec.ravel(), tvec.ravel()])
        grad = np.array([(centre_x(v0 + dv) - centre_x(v0 - dv)) / 2e-6
                         for dv in np.eye(6) * 1e-6])
        return math.sqrt(max(float(grad @ cov @ grad), 0.0))

    def _blend(self, pose: _Pose, vision: FrameGeometry) -> FrameGeometry:
        """A new keyframe's geometry: the solved pose moved `keyframe_blend` of the way to
        the vision's rotation and offsets."""
        from scipy.spatial.transform import Rotation

        a = self.params.keyframe_blend if vision.has_offsets else 0.0
        solved = Rotation.from_matrix(pose.rotation_c_from_k)
        towards = solved.inv() * Rotation.from_matrix(vision.rotation_c_from_k)
        rotation = (solved * Rotation.from_rotvec(a * towards.as_rotvec())).as_matrix()
        y = pose.centre_m[1] + (a * (vision.y_m - pose.centre_m[1]) if a else 0.0)
        z = pose.centre_m[2] + (a * (vision.z_m - pose.centre_m[2]) if a else 0.0)
        return FrameGeometry(vision.stamp_s, rotation, float(y), float(z))

    def _new_keyframe(self, image: np.ndarray, geometry: FrameGeometry, cv2: Any) -> None:
        """This frame becomes the keyframe: top the features up and range them all."""
        t = self.params.tracker
        pts = self._pts
        if len(pts) < t.redetect_below:
            mask = np.full(image.shape, 255, np.uint8)
            for x, y in pts:
                cv2.circle(mask, (round(x), round(y)), int(t.min_distance_px), 0, -1)
            vp = self._vanishing_point(geometry)
            if vp is not None and t.vanishing_point_mask_px > 0:
                cv2.circle(mask, vp, int(t.vanishing_point_mask_px), 0, -1)
            want = t.max_features - len(pts)
            new = cv2.goodFeaturesToTrack(image, want, t.quality_level, t.min_distance_px,
                                          mask=mask, blockSize=t.block_size) if want > 0 \
                else None
            if new is not None and len(new):
                pts = np.concatenate((pts, new.reshape(-1, 2).astype(float)))
        p = self.params
        xy = self._normalised(pts)
        bp = back_project(np.column_stack((xy, np.ones(len(xy)))), geometry.rotation_c_from_k,
                          geometry.y_m, geometry.z_m, self.half_width_m, self.half_height_m,
                          p.plane_margin)
        with np.errstate(invalid="ignore"):
            ok = bp.valid & (bp.along_m >= p.min_depth_m) & (bp.along_m <= p.max_depth_m)
        self._pts, self._kf_points, self._kf_ok, self._kf_plane = pts, bp.points_m, ok, \
            bp.plane
        self._kf_used = int(ok.sum())
        self._image, self._stamp_s = image, geometry.stamp_s
        self._last_yz = (geometry.y_m, geometry.z_m)
        self.keyframes += 1

    def _vanishing_point(self, g: FrameGeometry) -> tuple[int, int] | None:
        ahead = np.asarray(g.rotation_c_from_k, float)[:, 0]
        if ahead[2] <= 1e-6:
            return None
        u, v = self.camera.project(ahead.reshape(1, 3))[0]
        if not (math.isfinite(u) and math.isfinite(v)) or abs(u) > 1e5 or abs(v) > 1e5:
            return None
        return round(u), round(v)
