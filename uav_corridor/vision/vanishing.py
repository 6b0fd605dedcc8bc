"""Vanishing points by RANSAC and the camera rotation from them (seed eqs 2.1-2.8).

Everything works on the Gaussian sphere of the calibrated camera: a segment with normalised
end points p1, p2 spans the interpretation plane with unit normal n = (p1, 1) x (p2, 1); a
vanishing direction d (finite VP: d_z != 0; infinite VP: d_z = 0) is supported by the segment
when d lies within `inlier_threshold_rad` of that plane, |n . d| < sin(tau). For a finite VP
near the image centre this is the seed's distance consensus (eq 2.2: |n . d| is the distance
from the VP to the segment's line in normalised units, scaled by the cosines of the two rays);
for an infinite VP it is the angular consensus of eq 2.3 (the sine of the angle between the
segment and the VP direction, scaled by the cosine of the line's distance from the centre).
One test thus serves finite and infinite VPs, whatever the camera's attitude.

Search (seed 2.1.3-2.1.4, interpreted):
1. vertical direction: RANSAC over the vertical segments (L_v), a hypothesis from two of
   them, d_v = n_a x n_b, consensus over all segments (eq 2.1), refined on its inliers by
   least squares (smallest eigenvector of sum w n n^T);
2. horizontal directions: RANSAC with one segment of L_d u L_h per hypothesis: the direction
   in that segment's plane orthogonal to d_v, d_1 = d_v x n_c, and d_2 = d_v x d_1 (the
   orthogonality constraint of eqs 2.4-2.8 built into the hypothesis); the finite VP is the
   one of d_1, d_2 closest to the optical axis;
3. the joint least-squares refinement of the three orthogonal directions: Gauss-Newton on
   SO(3) minimising sum w_i (n_i . R e_k(i))^2 over the segments supporting axis k(i),
   re-assigning the segments each iteration.
With fewer than two usable vertical segments, hypotheses of all three directions come from
three segments of any class (the vertical then being the direction closest to the image's).

The GN step and the sampler are written here because no installed library does a constrained
multi-model consensus on SO(3) at this speed (scipy's least_squares costs milliseconds).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from uav_corridor.vision.params import RansacParams
from uav_corridor.vision.types import Axis, FailureReason, SegmentClass


@dataclass(frozen=True, eq=False)
class ManhattanFit:
    """The corridor-aligned Manhattan frame found in one image."""

    rotation: np.ndarray | None        # R_c_from_k, None when no frame was found
    support: np.ndarray                # (N,) int8 Axis
    inliers: tuple[int, int, int]      # per Axis AHEAD, LEFT, UP
    residuals_rad: tuple[float, float, float]
    support_fraction: float            # length fraction of segments supporting the frame
    reason: FailureReason | None       # None when the frame is usable for the corridor
    detail: str = ""


def plane_normals(points: np.ndarray) -> np.ndarray:
    """(N, 4) normalised end points x1, y1, x2, y2 -> (N, 3) unit interpretation-plane
    normals (p1, 1) x (p2, 1) in the camera optical frame."""
    x1, y1, x2, y2 = points.T
    n = np.column_stack((y1 - y2, x2 - x1, x1 * y2 - x2 * y1))
    return n / np.maximum(np.sqrt(np.einsum("ij,ij->i", n, n)), 1e-12)[:, None]


_P1, _P2 = [1, 2, 0], [2, 0, 1]


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (M, 3) arrays (np.cross is several times slower here)."""
    return a[:, _P1] * b[:, _P2] - a[:, _P2] * b[:, _P1]


def _unit_rows(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    norm = np.sqrt(np.einsum("ij,ij->i", v, v))
    return v / np.maximum(norm, 1e-12)[:, None], norm


def _weighted_pick(index: np.ndarray, weights: np.ndarray, draws: np.ndarray) -> np.ndarray:
    """Map uniform draws in [0, 1) to entries of `index`, with probability ~ weights."""
    cdf = np.cumsum(weights[index])
    pick = np.searchsorted(cdf, draws * cdf[-1], side="right")
    return index[np.minimum(pick, len(index) - 1)]


def corridor_axes(frame: np.ndarray) -> np.ndarray:
    """Order and sign three orthonormal directions (columns) as R_c_from_k.

    Up: the column closest to the camera's -y (valid for |roll|, |pitch| < 45 deg); ahead:
    of the two others the one closest to the optical axis, pointing forward; left = up x ahead
    (so det = +1).
    """
    up_index = int(np.argmax(np.abs(frame[1])))
    up = frame[:, up_index] * (-1.0 if frame[1, up_index] > 0 else 1.0)
    a, b = [k for k in range(3) if k != up_index]
    ahead_index = a if abs(frame[2, a]) >= abs(frame[2, b]) else b
    ahead = frame[:, ahead_index] * (-1.0 if frame[2, ahead_index] < 0 else 1.0)
    ahead = ahead - up * float(up @ ahead)
    ahead = ahead / math.sqrt(float(ahead @ ahead))
    left = np.array([up[1] * ahead[2] - up[2] * ahead[1], up[2] * ahead[0] - up[0] * ahead[2],
                     up[0] * ahead[1] - up[1] * ahead[0]])
    return np.column_stack((ahead, left, up))


#: rows of e_k x a for k = 0, 1, 2: (0, -a2, a1), (a2, 0, -a0), (-a1, a0, 0)
_JAC_PERM = np.array([[0, 2, 1], [2, 0, 0], [1, 0, 0]])
_JAC_SIGN = np.array([[0.0, -1.0, 1.0], [1.0, 0.0, -1.0], [-1.0, 1.0, 0.0]])


def _solve3(h: list[list[float]], g: list[float]) -> tuple[float, float, float] | None:
    """delta = -H^-1 g for a symmetric 3x3 H (Cramer's rule on floats: numpy's solve costs
    more than the whole step here); a tiny ridge fixes the gauge of an unobserved axis."""
    ridge = 1e-9 * (h[0][0] + h[1][1] + h[2][2]) + 1e-15
    a, b, c = h[0][0] + ridge, h[0][1], h[0][2]
    d, e = h[1][1] + ridge, h[1][2]
    f = h[2][2] + ridge
    c00, c01, c02 = d * f - e * e, c * e - b * f, b * e - c * d
    det = a * c00 + b * c01 + c * c02
    if not math.isfinite(det) or abs(det) < 1e-300:
        return None
    c11, c12, c22 = a * f - c * c, b * c - a * e, a * d - b * b
    g0, g1, g2 = g
    return (-(c00 * g0 + c01 * g1 + c02 * g2) / det, -(c01 * g0 + c11 * g1 + c12 * g2) / det,
            -(c02 * g0 + c12 * g1 + c22 * g2) / det)


class ManhattanSearch:
    """RANSAC + joint refinement of the three orthogonal vanishing directions."""

    def __init__(self, params: RansacParams) -> None:
        self.params = params
        self._sin_tau = math.sin(params.inlier_threshold_rad)
        # Uniform draws made once: every frame samples with the same (seeded) numbers, so
        # results are repeatable and no generator is built per frame.
        self._draws = np.random.default_rng(params.seed).random((3, params.iterations))
        self._guided = (3 * params.iterations) // 4

    def hypotheses(self, normals: np.ndarray, weights: np.ndarray,
                   labels: np.ndarray) -> np.ndarray:
        """(3, M, 3) candidate frames: [k, m] is direction k of frame m (orthonormal), from
        three segments a, b, c each: first = n_a x n_b, second = first x n_c, third =
        first x second.

        Guided (three quarters): a, b vertical segments, so first is the vertical VP, and c
        from L_d u L_h, so second is the direction of c's plane orthogonal to the vertical (a
        finite or horizontal VP); the orthogonality constraint is built in. Unguided (the
        rest, or all without two vertical segments): any three segments, in case the
        histogram split misleads. Segments are drawn with probability ~ length.
        """
        u = self._draws
        vertical = np.flatnonzero(labels == SegmentClass.VERTICAL)
        other = np.flatnonzero(labels != SegmentClass.VERTICAL)
        g = self._guided if len(vertical) >= 2 and len(other) else 0
        picks = _weighted_pick(np.arange(len(normals)), weights, u[:, g:])     # (3, M - g)
        if g:
            ab = _weighted_pick(vertical, weights, u[:2, :g])
            c = _weighted_pick(other, weights, u[2, :g])
            picks = np.concatenate((np.vstack((ab, c)), picks), axis=1)
        a, b, c = picks
        first, n1 = _unit_rows(_cross(normals[a], normals[b]))
        second, n2 = _unit_rows(_cross(first, normals[c]))
        keep = (n1 > 1e-9) & (n2 > 1e-9) & (a != b)
        first, second = first[keep], second[keep]
        return np.stack((first, second, _cross(first, second)))

    def score(self, normals: np.ndarray, weights: np.ndarray, frames: np.ndarray) -> np.ndarray:
        """Consensus (eq 2.1) of each frame (3, M, 3): the length of the segments supporting
        any of its three directions (eqs 2.2 / 2.3 as the one plane test)."""
        m = frames.shape[1]
        close = np.abs(normals @ frames.reshape(-1, 3).T) < self._sin_tau   # (N, 3M)
        return weights @ (close[:, :m] | close[:, m:2 * m] | close[:, 2 * m:])

    def assign(self, normals: np.ndarray, frame: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Nearest axis per segment, its residual |n . d| and the inlier mask."""
        proj = np.abs(normals @ frame)
        axis = np.argmin(proj, axis=1)
        resid = np.take_along_axis(proj, axis[:, None], axis=1)[:, 0]
        return axis, resid, resid < self._sin_tau

    def supported_axes(self, normals: np.ndarray, frame: np.ndarray,
                       margin: float = 1.0) -> np.ndarray:
        """(N,) how many of the frame's directions each segment supports (0 to 3), with the
        consensus threshold scaled by `margin`."""
        return np.count_nonzero(np.abs(normals @ frame) < margin * self._sin_tau, axis=1)

    def refine(self, normals: np.ndarray, weights: np.ndarray, frame: np.ndarray,
               iterations: int) -> np.ndarray:
        """Gauss-Newton on SO(3): minimise sum w (n_i . frame e_k(i))^2 over the inliers,
        frame <- frame exp([delta]x), re-assigning the segments every iteration.

        With a_i = frame^T n_i the residual is r_i = a_i[k], and d r_i / d delta = e_k x a_i,
        gathered from a_i with a per-axis permutation and sign (_JAC_PERM, _JAC_SIGN).
        """
        base = 3 * np.arange(len(normals))
        for _ in range(iterations):
            proj = normals @ frame
            flat = proj.ravel()
            axis = np.argmin(np.abs(proj), axis=1)
            resid = flat[base + axis]
            w = weights * (np.abs(resid) < self._sin_tau)
            jac = flat[base[:, None] + _JAC_PERM[axis]]
            jw = jac * (_JAC_SIGN[axis] * w[:, None])
            hess = (jw.T @ (jac * _JAC_SIGN[axis])).tolist()
            grad = (jw.T @ resid).tolist()
            delta = _solve3(hess, grad)
            if delta is None:
                break
            frame = frame @ cv2.Rodrigues(np.array(delta))[0]
            if delta[0] ** 2 + delta[1] ** 2 + delta[2] ** 2 < 1e-14:
                break
        return frame

    def fit(self, normals: np.ndarray, weights: np.ndarray, labels: np.ndarray) -> ManhattanFit:
        """The Manhattan frame of the segments (normals of their interpretation planes,
        weights = lengths, labels = SegmentClass); see the module docstring."""
        n = len(normals)
        params = self.params
        frames = self.hypotheses(normals, weights, labels)
        if frames.shape[1] == 0:
            return _no_frame(n, FailureReason.NO_HYPOTHESIS, "degenerate segments")
        if n > params.score_segments:          # rank on the longest segments only
            longest = np.argpartition(-weights, params.score_segments)[: params.score_segments]
            scores = self.score(normals[longest], weights[longest], frames)
        else:
            scores = self.score(normals, weights, frames)
        # local optimisation (LO-RANSAC): refine the best few, keep the best refined one
        if params.local_optimisations == 1:
            frame = self.refine(normals, weights, frames[:, int(np.argmax(scores))].T,
                                params.refine_iterations)
        else:
            top = np.argsort(-scores)[: params.local_optimisations]
            refined = np.stack([self.refine(normals, weights, frames[:, i].T,
                                            params.refine_iterations) for i in top])
            frame = refined[int(np.argmax(self.score(normals, weights,
                                                     refined.transpose(2, 0, 1))))]
        rotation = corridor_axes(frame)
        axis, resid, inl = self.assign(normals, rotation)
        support = np.where(inl, axis, Axis.NONE).astype(np.int8)
        fraction = float(weights @ inl) / max(float(weights.sum()), 1e-12)
        inliers, rms = axis_statistics(axis, resid, inl)
        if fraction < params.min_inlier_fraction:
            return ManhattanFit(None, support, inliers, rms, fraction,
                                FailureReason.NO_MANHATTAN_FRAME,
                                f"{100 * fraction:.0f}% of the segment length supports one "
                                f"(min {100 * params.min_inlier_fraction:.0f}%)")
        if sum(k >= params.min_axis_inliers for k in inliers) < 2:
            return ManhattanFit(None, support, inliers, rms, fraction,
                                FailureReason.DEGENERATE_GEOMETRY,
                                "fewer than two directions observed")
        reason, detail = None, ""
        corridor_angle = math.acos(min(1.0, float(rotation[2, 0])))
        if inliers[Axis.AHEAD] < params.min_axis_inliers:
            reason = FailureReason.NO_FINITE_VP
            detail = (f"{inliers[Axis.AHEAD]} segments converge ahead "
                      f"(min {params.min_axis_inliers})")
        elif corridor_angle > params.max_corridor_angle_rad:
            reason = FailureReason.NO_FINITE_VP
            detail = (f"the corridor axis is {math.degrees(corridor_angle):.0f} deg from the "
                      f"optical axis (max {math.degrees(params.max_corridor_angle_rad):.0f})")
        return ManhattanFit(rotation, support, inliers, rms, fraction, reason, detail)


def axis_statistics(axis: np.ndarray, resid: np.ndarray, inl: np.ndarray
                    ) -> tuple[tuple[int, int, int], tuple[float, float, float]]:
    """Supporting segments per axis and their RMS angle to it (radians, NaN if none)."""
    counts = np.bincount(axis[inl], minlength=3).tolist()
    sq = np.bincount(axis[inl], weights=np.arcsin(np.minimum(resid[inl], 1.0)) ** 2,
                     minlength=3).tolist()
    rms = [math.sqrt(q / k) if k else math.nan for q, k in zip(sq, counts, strict=True)]
    return (counts[0], counts[1], counts[2]), (rms[0], rms[1], rms[2])


def _no_frame(n: int, reason: FailureReason, detail: str) -> ManhattanFit:
    return ManhattanFit(None, np.full(n, Axis.NONE, np.int8), (0, 0, 0),
                        (math.nan, math.nan, math.nan), 0.0, reason, detail)
