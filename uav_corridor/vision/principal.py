"""Principal corridor-edge lines per quadrant (seed 2.1.5) and the offsets (seed 2.1.6).

De-rotation: a ray r_c = (x, y, 1) of the normalised image is expressed in the corridor axes,
r_k = R_c_from_k^T r_c, and projected into a virtual camera looking exactly along the corridor
(x right = -y_k, y down = -z_k): (u', v') = (-r_k,y / r_k,x, -r_k,z / r_k,x). In that image the
finite VP is the origin and an edge parallel to the corridor at (dy, dz) = (y_e - y, z_e - z)
from the camera is the ray from the origin with direction (-dy, -dz), whatever the depth.

Quadrants (signs of u', v'): right-ceiling (+, -), right-floor (+, +), left-ceiling (-, -),
left-floor (-, +). Per quadrant the seed's weighted covariance about the VP,
C = sum_n w_n [x_n^2, x_n y_n; x_n y_n, y_n^2] over the end points of the supporting segments,
gives the edge direction as its principal eigenvector; w_n = exp(-0.5 theta_n^2 / sigma^2)
with theta_n the angle between end point n and the previous line, iterated from the strongest
mode of the quadrant's length-weighted angle histogram.

Offsets, exactly (pinhole camera inside a rectangular corridor of half-width W, half-height
H, camera at lateral y and height z): the edges have tan(angle) t = |dz| / |dy| with
|dy| = W + y (right) or W - y (left), |dz| = H - z (ceiling) or H + z (floor). Hence
log t_LC - log t_RC = log t_LF - log t_RF = log((W + y) / (W - y)) and
log t_RF - log t_RC = log t_LF - log t_LC = log((H + z) / (H - z)), and
y / W = tanh(D_y / 2), z / H = tanh(D_z / 2) with D_y, D_z those log-ratio differences
(averaged over the two pairs when all four edges are seen; their disagreement is the pose
residual, zero for a perfect rectangular corridor).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from functools import cache

import numpy as np

from uav_corridor.vision.types import PrincipalLineParams, Quadrant

_NQ = 4
#: (sign of u', sign of v') of each Quadrant in the de-rotated image
QUADRANT_SIGNS = ((1.0, -1.0), (1.0, 1.0), (-1.0, -1.0), (-1.0, 1.0))


@dataclass(frozen=True)
class QuadrantFit:
    """Principal-line angles (de-rotated image, from its horizontal, in (0, pi/2)) per
    quadrant, NaN where a quadrant has no support."""

    angle_rad: tuple[float, float, float, float]
    n_segments: tuple[int, int, int, int]
    weight: tuple[float, float, float, float]


@dataclass(frozen=True)
class Offsets:
    """Normalised offsets y_r = y / W, z_r = z / H and the log-slope residual (or None)."""

    lateral: float
    vertical: float
    residual: float | None


def derotate(points: np.ndarray, rotation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(M, 2) normalised image points -> (M, 2) de-rotated points and a mask of the points
    whose ray points ahead along the corridor (r_k,x > 0)."""
    rays_k = points @ rotation[:2] + rotation[2]          # rows r_c^T R = (R^T r_c)^T
    ahead = rays_k[:, 0]
    valid = ahead > 1e-6
    safe = np.where(valid, ahead, 1.0)
    return np.column_stack((-rays_k[:, 1] / safe, -rays_k[:, 2] / safe)), valid


def reproject(points: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """(M, 2) de-rotated points -> (M, 2) normalised image points (inverse of derotate)."""
    rays_k = np.column_stack((np.ones(len(points)), -points[:, 0], -points[:, 1]))
    rays_c = rays_k @ rotation.T
    return rays_c[:, :2] / rays_c[:, 2:3]


def fit_quadrants(segments: np.ndarray, rotation: np.ndarray, params: PrincipalLineParams,
                  lateral: np.ndarray | None = None, vertical: np.ndarray | None = None,
                  pixel: float = 0.005) -> QuadrantFit:
    """Principal lines from the segments (N, 4, normalised) that support the corridor axis;
    `lateral` and `vertical` (M, 4, normalised) are the segments supporting the corridor's
    y and z axes, used as evidence against candidate edges (see `_violations`); `pixel` is
    one pixel in normalised units (1 / f)."""
    empty = QuadrantFit((math.nan,) * 4, (0, 0, 0, 0), (0.0, 0.0, 0.0, 0.0))
    n_ahead = len(segments)
    if n_ahead == 0:
        return empty
    evidence = [e for e in (lateral, vertical) if e is not None and len(e)]
    every = np.concatenate([segments, *evidence]) if evidence else segments
    pts, valid = derotate(every.reshape(-1, 2), rotation)             # one pass for all
    pts, valid = pts.reshape(-1, 2, 2), valid.reshape(-1, 2)
    n_lat = len(lateral) if lateral is not None else 0
    ahead = pts[:n_ahead]
    sign = ahead > 0
    ok = valid[:n_ahead].all(axis=1) & (sign[:, 0] == sign[:, 1]).all(axis=1) & \
        (ahead[:, :, 0] != 0).all(axis=1) & (ahead[:, :, 1] != 0).all(axis=1)
    if not ok.any():
        return empty
    quadrant = (2 * ~sign[ok, 0, 0] + sign[ok, 0, 1]).astype(np.intp)
    folded = np.abs(ahead[ok])                              # every quadrant onto (+, +)
    x, y = folded[:, :, 0], folded[:, :, 1]
    radius = np.sqrt(x * x + y * y)
    seg_phi = np.arctan2(y[:, 0] + y[:, 1], x[:, 0] + x[:, 1])
    # each segment weighs the span of log depth it covers, |log(r_1 / r_2)| (the de-rotated
    # radius is inversely proportional to depth): a corner runs continuously along the
    # corridor, door tops and boards are short pieces near the camera
    r_safe = np.maximum(radius, max(params.min_radius, 1e-3))
    coverage = np.abs(np.log(r_safe[:, 0] / r_safe[:, 1]))
    line = _candidates(seg_phi, coverage, quadrant, params)          # (4, K)
    k = line.shape[1]
    onehot_seg = _ONE_HOT[quadrant]                                  # (S, 4)
    onehot_pt = np.repeat(onehot_seg, 2, axis=0)                     # (2S, 4)
    q2 = np.repeat(quadrant, 2)
    phi = np.arctan2(y, x).ravel()
    xv, yv = x.ravel(), y.ravel()
    moments = np.column_stack((xv * xv, yv * yv, xv * yv))
    moments[radius.ravel() < params.min_radius] = 0.0
    c = 0.5 / params.sigma_rad ** 2
    for _ in range(params.iterations):                  # the seed's iterated covariance fit
        theta = phi[:, None] - line[q2]
        w = np.exp(-c * theta * theta)                               # (2S, K)
        m = (onehot_pt.T @ (w[:, :, None] * moments[:, None, :]).reshape(len(w), -1))
        m = m.reshape(_NQ, k, 3)                                      # sxx, syy, sxy
        new = 0.5 * np.arctan2(2 * m[:, :, 2], m[:, :, 0] - m[:, :, 1])
        line = np.where((m[:, :, 0] + m[:, :, 1] > 0) & (line >= 0), new, line)
    d = seg_phi[:, None] - line[quadrant]
    support = onehot_seg.T @ (np.exp(-c * d * d) * coverage[:, None])  # (4, K)
    count = onehot_seg.T @ (np.abs(d) < 2 * params.sigma_rad)
    usable = (count >= params.min_segments) & (line > 0) & (line < math.pi / 2)
    if evidence:
        ev_pts, ev_valid = pts[n_ahead:].reshape(-1, 2), valid[n_ahead:].ravel()
        ev_sign = np.repeat(np.where(np.arange(len(every) - n_ahead) < n_lat, -1.0, 1.0), 2)
        usable &= _violations(line, ev_pts[ev_valid], ev_sign[ev_valid], params, pixel) < \
            params.max_violations
    # candidates that converged onto an earlier (stronger) one are dropped
    same = np.abs(line[:, :, None] - line[:, None, :]) < 0.5 * params.sigma_rad
    usable &= ~(same & _EARLIER[:k, :k] & usable[:, None, :]).any(axis=2)
    choice = _select(line, np.where(usable, support, 0.0), usable, params.max_residual)
    angles = tuple(float(line[q, j]) if j >= 0 else math.nan for q, j in enumerate(choice))
    return QuadrantFit(angles,
                       tuple(int(count[q, j]) if j >= 0 else 0 for q, j in enumerate(choice)),
                       tuple(float(support[q, j]) if j >= 0 else 0.0
                             for q, j in enumerate(choice)))


_ONE_HOT = np.eye(_NQ)
_EARLIER = np.tril(np.ones((8, 8), bool), -1)        # [k, j]: j < k


def _violations(line: np.ndarray, points: np.ndarray, sign: np.ndarray,
                params: PrincipalLineParams, pixel: float) -> np.ndarray:
    """(4, K) evidence end points contradicting each candidate edge.

    In the de-rotated image a wall lies between the horizontal axis and its two edges, the
    floor and the ceiling beyond them: an end point of a vertical segment (sign +1, on a
    wall) cannot lie beyond the true edge's angle, one of a lateral segment (sign -1, across
    the floor or ceiling) cannot lie short of it. An inner line (floor tiles, door tops,
    lights) has such end points on its wrong side. Points near the VP (the far end of the
    corridor) are no evidence; the tolerance is 2 sigma plus `evidence_margin_px`.
    """
    radius = np.sqrt(points[:, 0] ** 2 + points[:, 1] ** 2)
    far = radius >= params.evidence_min_radius
    points, sign, radius = points[far], sign[far], radius[far]
    quadrant = (2 * (points[:, 0] < 0) + (points[:, 1] > 0)).astype(np.intp)
    phi = np.arctan2(np.abs(points[:, 1]), np.abs(points[:, 0]))
    tol = 2.0 * params.sigma_rad + params.evidence_margin_px * pixel / radius
    beyond = sign[:, None] * (phi[:, None] - line[quadrant]) > tol[:, None]  # (P, K)
    return _ONE_HOT[quadrant].T @ beyond


def _candidates(seg_phi: np.ndarray, weight: np.ndarray, quadrant: np.ndarray,
                params: PrincipalLineParams) -> np.ndarray:
    """(4, K) initial line angles: the K strongest modes of each quadrant's weighted
    histogram of segment angles (box-smoothed over +-sigma), -1 where there are fewer (a
    finite sentinel: NaN would spread through the one-hot sums)."""
    bins = params.histogram_bins
    index = quadrant * bins + np.minimum((seg_phi * (2 / math.pi * bins)).astype(np.intp),
                                         bins - 1)
    hist = np.bincount(index, weights=weight, minlength=_NQ * bins).reshape(_NQ, bins)
    half = max(1, round(params.sigma_rad / (math.pi / 2) * bins))
    csum = np.zeros((_NQ, bins + 2 * half + 1))
    np.cumsum(hist, axis=1, out=csum[:, half + 1: half + 1 + bins])
    csum[:, half + 1 + bins:] = csum[:, half + bins: half + bins + 1]
    smooth = csum[:, 2 * half + 1:] - csum[:, :bins]                 # box sum over +-half
    padded = np.full((_NQ, bins + 2), -1.0)
    padded[:, 1:-1] = smooth
    score = np.where((smooth > 0) & (smooth >= padded[:, :-2]) & (smooth > padded[:, 2:]),
                     smooth, -1.0)
    order = np.argsort(-score, axis=1, kind="stable")[:, : params.candidates]
    angle = (order + 0.5) * (math.pi / 2 / bins)
    return np.where(np.take_along_axis(score, order, axis=1) > 0, angle, -1.0)


@cache
def _combinations(k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every choice of one of k candidates or none (-1) per quadrant with at least three
    lines: (C, 4) choices, clipped indices and the mask of the four-line ones."""
    combos = np.array([c for c in itertools.product(range(-1, k), repeat=_NQ)
                       if sum(x >= 0 for x in c) >= 3], np.intp)
    return combos, np.maximum(combos, 0), (combos >= 0).all(axis=1)


def _select(line: np.ndarray, support: np.ndarray, usable: np.ndarray,
            max_residual: float) -> list[int]:
    """One candidate (or -1) per quadrant: the strongest four-line choice whose log-slope
    residual is within `max_residual`, else the strongest choice of three lines (which
    determines the offsets exactly, without a check)."""
    combos, index, four = _combinations(line.shape[1])
    quad = np.arange(_NQ)
    present = combos >= 0
    allowed = (~present | usable[quad, index]).all(axis=1)
    logt = np.log(np.tan(np.where(usable, line, 0.5)))[quad, index]        # (C, 4)
    residual = (logt[:, 2] - logt[:, 0]) - (logt[:, 3] - logt[:, 1])
    allowed &= ~four | (np.abs(residual) <= max_residual)
    if not allowed.any():       # fewer than three usable quadrants: the strongest of each
        return [int(np.argmax(support[q])) if usable[q].any() else -1 for q in range(_NQ)]
    rank = np.where(allowed, (support[quad, index] * present).sum(axis=1) + 1e9 * four, -1.0)
    return combos[int(np.argmax(rank))].tolist()


def offsets(angle_rad: tuple[float, ...]) -> Offsets | None:
    """y_r, z_r from the principal-line angles (NaN = missing); None when fewer than three
    lines or no pair for one of the offsets (see the module docstring)."""
    logt = [math.log(math.tan(a)) if math.isfinite(a) else math.nan for a in angle_rad]
    rc, rf, lc, lf = (logt[q] for q in (Quadrant.RIGHT_CEILING, Quadrant.RIGHT_FLOOR,
                                        Quadrant.LEFT_CEILING, Quadrant.LEFT_FLOOR))
    d_y = [d for d in (lc - rc, lf - rf) if math.isfinite(d)]
    d_z = [d for d in (rf - rc, lf - lc) if math.isfinite(d)]
    if not d_y or not d_z:
        return None
    residual = (lc - rc) - (lf - rf) if len(d_y) == 2 else None
    return Offsets(math.tanh(0.5 * sum(d_y) / len(d_y)), math.tanh(0.5 * sum(d_z) / len(d_z)),
                   residual)
