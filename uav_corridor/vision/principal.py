"""Principal corridor-edge lines per quadrant (seed 2.1.5) and the offsets (seed 2.1.6).

De-rotation: a ray r_c = (x, y, 1) of the normalised image is expressed in the corridor axes,
r_k = R_c_from_k^T r_c, and projected into a virtual camera looking exactly along the corridor
(x right = -y_k, y down = -z_k): (u', v') = (-r_k,y / r_k,x, -r_k,z / r_k,x). In that image the
finite VP is the origin and an edge parallel to the corridor at (dy, dz) = (y_e - y, z_e - z)
from the camera is the ray from the origin with direction (-dy, -dz), whatever the depth.

Quadrants (signs of u', v'): right-ceiling (+, -), right-floor (+, +), left-ceiling (-, -),
left-floor (-, +). A quadrant holds more lines through the VP than its corner (door tops,
rails, trims, tile joints, light strips), so it gets several *candidate* lines: its segments
grouped by angle, each group's line the seed's covariance fit about the VP
(C = sum_n [x_n^2, x_n y_n; x_n y_n, y_n^2] over the group's end points, the line its
principal eigenvector), with the evidence about it from the wall and floor structure
(`Candidates`). `cross_section.choose` then picks one candidate (or none) per quadrant as a
whole rectangle.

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

import math
from dataclasses import dataclass, replace

import numpy as np

from uav_corridor.vision import cross_section
from uav_corridor.vision.params import CrossSectionParams, PrincipalLineParams
from uav_corridor.vision.types import FailureReason, OffsetPrior, Quadrant

_NQ = 4
#: (sign of u', sign of v') of each Quadrant in the de-rotated image
QUADRANT_SIGNS = ((1.0, -1.0), (1.0, 1.0), (-1.0, -1.0), (-1.0, 1.0))


@dataclass(frozen=True)
class QuadrantFit:
    """Principal-line angles (de-rotated image, from its horizontal, in (0, pi/2)) per
    quadrant, NaN where a quadrant has no chosen edge, and the chosen cross-section
    (`cross_section.choose`): offsets, implied aspect, residual, confidence and the
    distinct hypotheses; `reason` says why there is none."""

    angle_rad: tuple[float, float, float, float]
    n_segments: tuple[int, int, int, int]
    weight: tuple[float, float, float, float]
    lateral: float | None = None
    vertical: float | None = None
    aspect: float | None = None
    residual: float | None = None
    confidence: float | None = None
    margin: float | None = None
    score: float | None = None
    hypotheses: tuple[cross_section.Hypothesis, ...] = ()
    reason: FailureReason | None = FailureReason.NO_PRINCIPAL_LINE
    detail: str = "no segment along the corridor"


_EMPTY_FIT = QuadrantFit((math.nan,) * 4, (0, 0, 0, 0), (0.0, 0.0, 0.0, 0.0))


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


@dataclass(frozen=True, eq=False)
class Candidates:
    """Candidate edge lines per quadrant and the evidence about each, all (4, K) arrays
    (quadrant, candidate): the de-rotated angle (from the horizontal axis, in (0, pi/2);
    -1 where there is no candidate), the log-depth coverage of the supporting segments, how
    many there are, and the end points of wall (vertical) and floor/ceiling (lateral)
    segments that contradict the line (`*_violations`: a wall segment beyond it, a lateral
    one short of it) or end on it from the right side (`*_ends`: structure that stops at a
    corner, e.g. door frames at the floor, tile joints at the walls), and whether another
    candidate lies within `neighbour_rad` inside or outside it (a baseboard top just inside
    the floor corner, a cornice edge just inside the ceiling corner)."""

    angle: np.ndarray
    support: np.ndarray
    count: np.ndarray
    vertical_violations: np.ndarray
    lateral_violations: np.ndarray
    vertical_ends: np.ndarray
    lateral_ends: np.ndarray
    usable: np.ndarray
    inner_neighbour: np.ndarray   # another candidate just inside (towards the horizontal)
    outer_neighbour: np.ndarray   # ... just outside (towards the vertical axis)

    @property
    def k(self) -> int:
        return self.angle.shape[1]


def fit_quadrants(segments: np.ndarray, rotation: np.ndarray, params: PrincipalLineParams,
                  lateral: np.ndarray | None = None, vertical: np.ndarray | None = None,
                  pixel: float = 0.005, aspect: float | None = None,
                  prior: OffsetPrior | None = None,
                  section: CrossSectionParams | None = None,
                  min_lines: int | None = None) -> QuadrantFit:
    """Principal lines from the segments (N, 4, normalised) that support the corridor axis;
    `lateral` and `vertical` (M, 4, normalised) are the segments supporting the corridor's
    y and z axes, used as evidence about candidate edges (`Candidates`); `pixel` is one pixel
    in normalised units (1 / f); `aspect` the known height / width; `prior` a predicted
    offset that gates the hypotheses (`cross_section.choose`); `min_lines` the edges a
    hypothesis needs (default 3, 2 with the aspect)."""
    cand = candidates(segments, rotation, params, lateral, vertical, pixel)
    if cand is None:
        return _EMPTY_FIT
    choice = cross_section.choose(cand, section or CrossSectionParams(), aspect, prior,
                                  min_lines, params.max_violations)
    best = choice.best
    if best is None:           # no pose: each quadrant's strongest candidate, for display
        strongest = np.argmax(np.where(cand.usable, cand.support, -1.0), axis=1)
        has = cand.usable.any(axis=1)
        return replace(_EMPTY_FIT, reason=choice.reason, detail=choice.detail,
                       confidence=choice.confidence, margin=choice.margin,
                       hypotheses=choice.hypotheses, angle_rad=tuple(
                           float(cand.angle[q, strongest[q]]) if has[q] else math.nan
                           for q in range(_NQ)),
                       n_segments=tuple(int(cand.count[q, strongest[q]]) if has[q] else 0
                                        for q in range(_NQ)))
    angles = tuple(float(cand.angle[q, j]) if j >= 0 else math.nan
                   for q, j in enumerate(best.lines))
    return QuadrantFit(
        angles, tuple(int(cand.count[q, j]) if j >= 0 else 0 for q, j in enumerate(best.lines)),
        tuple(float(cand.support[q, j]) if j >= 0 else 0.0 for q, j in enumerate(best.lines)),
        lateral=best.lateral, vertical=best.vertical, aspect=best.aspect,
        residual=best.residual, confidence=choice.confidence, margin=choice.margin,
        score=best.score,
        hypotheses=choice.hypotheses, reason=choice.reason, detail=choice.detail)


def candidates(segments: np.ndarray, rotation: np.ndarray, params: PrincipalLineParams,
               lateral: np.ndarray | None = None, vertical: np.ndarray | None = None,
               pixel: float = 0.005) -> Candidates | None:
    """The candidate lines of each quadrant with their evidence (None: no segment ahead)."""
    n_ahead = len(segments)
    if n_ahead == 0:
        return None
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
        return None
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
    line, support, count = _clusters(seg_phi, coverage, quadrant, folded, radius, params)
    usable = (count >= params.min_segments) & (line > 0) & (line < math.pi / 2)
    if evidence:
        ev_valid = valid[n_ahead:].all(axis=1)
        kind = np.where(np.arange(len(every) - n_ahead) < n_lat, -1.0, 1.0)
        ev = _evidence(line, _evidence_points(pts[n_ahead:][ev_valid], kind[ev_valid],
                                              params, pixel))
    else:
        zeros = np.zeros(line.shape)
        ev = (zeros, zeros, zeros, zeros)
    gap = line[:, None, :] - line[:, :, None]           # [q, j, i]: line i - line j
    # a neighbour is a candidate that is not ruled out by its own evidence
    standing = usable & (ev[0] + ev[1] < params.max_violations)
    near = usable[:, :, None] & standing[:, None, :] & (np.abs(gap) < params.neighbour_rad)
    return Candidates(np.where(usable, line, -1.0), np.where(usable, support, 0.0), count,
                      *ev, usable, (near & (gap < 0)).any(axis=2),
                      (near & (gap > 0)).any(axis=2))


_ONE_HOT = np.eye(_NQ)
_EARLIER = np.tril(np.ones((8, 8), bool), -1)        # [k, j]: j < k


@dataclass(frozen=True, eq=False)
class _EvidencePoints:
    """End points of the wall (sign +1) and floor / ceiling (sign -1) segments in the
    de-rotated image: quadrant, folded angle, whether the segment lies on its own side of the
    point (inside for wall segments, outside for lateral ones) and the angular tolerance."""

    quadrant: np.ndarray
    phi: np.ndarray
    sign: np.ndarray
    own_side: np.ndarray
    tol: np.ndarray


def _evidence_points(segments: np.ndarray, kind: np.ndarray, params: PrincipalLineParams,
                     pixel: float) -> _EvidencePoints:
    points = segments.reshape(-1, 2)
    other = segments[:, ::-1].reshape(-1, 2)          # the other end of each end point's segment
    sign = np.repeat(kind, 2)
    radius = np.sqrt(points[:, 0] ** 2 + points[:, 1] ** 2)
    far = radius >= params.evidence_min_radius
    points, other, sign, radius = points[far], other[far], sign[far], radius[far]
    su, sv = np.where(points[:, 0] < 0, -1.0, 1.0), np.where(points[:, 1] < 0, -1.0, 1.0)
    quadrant = (2 * (su < 0) + (sv > 0)).astype(np.intp)
    phi = np.arctan2(np.abs(points[:, 1]), np.abs(points[:, 0]))
    # which way the segment goes from this end, in the folded quadrant: towards larger
    # angles (the floor / ceiling side) or smaller ones (the wall side)
    du, dv = (other[:, 0] - points[:, 0]) * su, (other[:, 1] - points[:, 1]) * sv
    outward = (-np.sin(phi) * du + np.cos(phi) * dv) > 0
    own_side = np.where(sign > 0, ~outward, outward)
    tol = params.evidence_tolerance_rad + params.evidence_margin_px * pixel / radius
    return _EvidencePoints(quadrant, phi, sign, own_side, tol)


def _evidence(line: np.ndarray, ep: _EvidencePoints
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(4, K) counts of evidence end points against and for each candidate edge.

    In the de-rotated image a wall lies between the horizontal axis and its two edges, the
    floor and the ceiling beyond them: an end point of a vertical segment (sign +1, on a
    wall) cannot lie beyond the true edge's angle, one of a lateral segment (sign -1, across
    the floor or ceiling) cannot lie short of it (violations). Wall structure stops at the
    corners (door frames at the floor and ceiling) and floor structure at the walls (tile
    joints): an end point on the line whose segment lies on its own side (wall segments
    inside, lateral ones outside) is a structure end, evidence for a corner. Points near the
    VP (the far end of the corridor) are no evidence; the tolerance is
    `evidence_tolerance_rad` plus `evidence_margin_px` (blur lengthens segments).
    """
    offset = ep.sign[:, None] * (ep.phi[:, None] - line[ep.quadrant])   # > 0: wrong side
    beyond = offset > ep.tol[:, None]
    on = (np.abs(offset) <= ep.tol[:, None]) & ep.own_side[:, None]
    onehot = _ONE_HOT[ep.quadrant].T
    wall, floor = (ep.sign > 0)[:, None], (ep.sign < 0)[:, None]
    return (onehot @ (beyond & wall), onehot @ (beyond & floor), onehot @ (on & wall),
            onehot @ (on & floor))


def _clusters(seg_phi: np.ndarray, coverage: np.ndarray, quadrant: np.ndarray,
              folded: np.ndarray, radius: np.ndarray, params: PrincipalLineParams
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(4, K) candidate lines: segments of a quadrant grouped by angle (a new group wherever
    the sorted angles jump by more than `cluster_tolerance_rad`), the K groups of largest
    log-depth coverage; each line is the seed's covariance fit (principal direction through
    the VP) of its group's end points. Returns angles (-1 where a quadrant has fewer), the
    groups' coverage and their segment counts."""
    order = np.lexsort((seg_phi, quadrant))
    q_sorted, phi_sorted = quadrant[order], seg_phi[order]
    new = np.ones(len(order), bool)
    new[1:] = (np.diff(phi_sorted) > params.cluster_tolerance_rad) | (np.diff(q_sorted) != 0)
    starts = np.flatnonzero(new)
    n_groups = len(starts)
    g_quadrant = q_sorted[starts]
    # per segment: 1, coverage, coverage * angle and the end points' moments (those near the
    # VP left out), summed over each group in one pass (groups are contiguous once sorted)
    xy = np.where((radius < params.min_radius)[:, :, None], 0.0, folded)
    x, y = xy[:, :, 0], xy[:, :, 1]
    per = np.empty((len(order), 6))
    per[:, 0] = 1.0
    per[:, 1] = coverage
    per[:, 2] = coverage * seg_phi
    per[:, 3] = (x * x).sum(axis=1)
    per[:, 4] = (y * y).sum(axis=1)
    per[:, 5] = (x * y).sum(axis=1)
    sums = np.add.reduceat(per[order], starts, axis=0)
    g_count, g_cover, mxx, myy, mxy = sums[:, 0], sums[:, 1], sums[:, 3], sums[:, 4], \
        sums[:, 5]
    g_angle = np.where(mxx + myy > 0, 0.5 * np.arctan2(2 * mxy, mxx - myy),
                       sums[:, 2] / np.maximum(g_cover, 1e-12))
    rank_order = np.lexsort((-g_cover, g_quadrant))
    first = np.searchsorted(g_quadrant[rank_order], np.arange(_NQ))
    rank = np.arange(n_groups) - first[g_quadrant[rank_order]]
    k = params.candidates
    keep = rank < k
    sel = rank_order[keep]
    line = np.full((_NQ, k), -1.0)
    support, count = np.zeros((_NQ, k)), np.zeros((_NQ, k))
    line[g_quadrant[sel], rank[keep]] = g_angle[sel]
    support[g_quadrant[sel], rank[keep]] = g_cover[sel]
    count[g_quadrant[sel], rank[keep]] = g_count[sel]
    return line, support, count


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
