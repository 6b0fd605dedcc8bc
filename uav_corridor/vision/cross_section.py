"""The corridor's cross-section as one rectangle: choosing an edge per quadrant jointly.

In the de-rotated image (see `principal`) the four corridor edges of a W x H rectangle seen
from (y, z) have log slopes L_q = log tan(phi_q)

    L_RC = S - D_y/2 - D_z/2      L_RF = S - D_y/2 + D_z/2
    L_LC = S + D_y/2 - D_z/2      L_LF = S + D_y/2 + D_z/2

with D_y = log((W + y) / (W - y)), D_z = log((H + z) / (H - z)) and
S = log(H / W) - log cosh(D_z / 2) + log cosh(D_y / 2). So y / W = tanh(D_y / 2),
z / H = tanh(D_z / 2), and the aspect H / W = exp(S + log cosh(D_z / 2) - log cosh(D_y / 2)).
Four edges over-determine the three unknowns (one redundant constraint, the residual
(L_LC - L_RC) - (L_LF - L_RF)); a known aspect adds one more (then two edges suffice).

A *hypothesis* picks one candidate line (or none) per quadrant. Its score is a log posterior
odds against "every line is clutter": per quadrant the corner is one of its n_q candidates
(prior `detection_rate / n_q` each, times the likelihood ratio of the line's evidence,
`line_evidence`) or none (`1 - detection_rate`); each redundant constraint adds
`consistency_gain` less half its weighted least-squares chi-square; without a known aspect
the implied aspect pays a log-normal prior. A hypothesis with a chi-square beyond the gate,
an implausible aspect, or (with a temporal `OffsetPrior`) offsets outside the gate is ruled
out. All hypotheses are solved at once
(batched 3x3 normal equations, three Gauss-Newton steps for the aspect's log cosh terms).

The best hypothesis is the answer. Its *confidence* is the posterior probability of its
cross-section (the hypotheses whose offsets are within `distinct_offset` of it) against
every other hypothesis and against the choices with too few lines for a pose ("the
corners are not all among the candidates"); its *margin* the log odds of that.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from functools import cache
from typing import TYPE_CHECKING

import numpy as np

from uav_corridor.vision.params import CrossSectionParams
from uav_corridor.vision.types import FailureReason, OffsetPrior

if TYPE_CHECKING:
    from uav_corridor.vision.principal import Candidates

_NQ = 4
#: design rows (S, D_y, D_z) of the quadrants RC, RF, LC, LF
_ROWS = np.array([[1.0, -0.5, -0.5], [1.0, -0.5, 0.5], [1.0, 0.5, -0.5], [1.0, 0.5, 0.5]])
_QUAD = np.arange(_NQ)
#: hypotheses kept in the result (the best of each distinct cross-section)
MAX_HYPOTHESES = 4



@dataclass(frozen=True)
class Hypothesis:
    lines: tuple[int, ...]       # candidate index per quadrant, -1: none
    lateral: float               # y_r
    vertical: float              # z_r
    aspect: float                # implied (or known) height / width
    residual: float | None       # log-slope residual of four lines
    chi2: float
    score: float


@dataclass(frozen=True)
class Choice:
    best: Hypothesis | None
    hypotheses: tuple[Hypothesis, ...]   # best of each distinct cross-section, best first
    margin: float                        # inf when there is no different hypothesis
    confidence: float
    reason: FailureReason | None
    detail: str


@cache
def _slot_combinations(m: int) -> np.ndarray:
    """Every choice of a slot 0..m per quadrant (slot m: no line): (( m + 1)^4, 4)."""
    return np.array(list(itertools.product(range(m + 1), repeat=_NQ)), np.intp)


def line_evidence(cand: Candidates, p: CrossSectionParams) -> np.ndarray:
    """(4, K) log-likelihood ratio of each candidate being its quadrant's corner rather than
    clutter, from its coverage (absolute and relative to the quadrant's best), the structure
    ending on it and the evidence against it (a logistic model: docs/vision.md)."""
    best = np.maximum(cand.support.max(axis=1, keepdims=True), 1e-9)
    ends = np.minimum(cand.vertical_ends + cand.lateral_ends, p.end_cap)
    violations = np.minimum(cand.vertical_violations + cand.lateral_violations,
                            p.violation_cap)
    return p.edge_bias + p.support_gain * np.minimum(cand.support, p.support_cap) + \
        p.relative_support_gain * cand.support / best + p.end_gain * ends - \
        p.violation_cost * violations + p.inner_neighbour_gain * cand.inner_neighbour + \
        p.outer_neighbour_gain * cand.outer_neighbour


def choose(cand: Candidates, p: CrossSectionParams, aspect: float | None = None,
           prior: OffsetPrior | None = None, min_lines: int | None = None,
           max_violations: int = 2) -> Choice:
    """The best hypothesis, its margin and confidence (or a failure reason); hypotheses
    have at least `min_lines` edges (default 3, or 2 with the known `aspect`), and no edge
    with `max_violations` evidence points on its wrong side."""
    known = aspect is not None and aspect > 0
    violations = cand.vertical_violations + cand.lateral_violations
    evidence = np.where(cand.usable & (violations < max_violations), line_evidence(cand, p),
                        -np.inf)
    # per quadrant the best few candidates that are not clearly clutter, then every choice
    # of one of them (or none) per quadrant
    m = min(p.max_candidates, cand.k)
    order = np.argsort(-evidence, axis=1, kind="stable")[:, :m]
    best = np.take_along_axis(evidence, order, axis=1)
    slots = np.full((_NQ, m + 1), -2, np.intp)               # -2: no such slot, -1: none
    slots[:, :m] = np.where(best >= p.prune_llr, order, -2)
    slots[:, m] = -1
    index = slots[_QUAD, _slot_combinations(m)]              # (C, 4)
    present = index >= 0
    n_lines = present.sum(axis=1)
    exists = (index > -2).all(axis=1)
    keep = exists & (n_lines >= (min_lines or (2 if known else 3)))
    if not keep.any():
        return _failure(FailureReason.NO_PRINCIPAL_LINE, "fewer usable edges than needed")
    # log posterior odds against "all clutter": per quadrant, its corner is one of its n_q
    # candidates (detection_rate / n_q each) or none; each redundant constraint met adds the
    # consistency gain less half its chi-square; the aspect pays its prior
    n_q = np.maximum(cand.usable.sum(axis=1), 1)
    chosen_llr = evidence + np.log(p.detection_rate / n_q)[:, None]
    line_terms = np.where(present, chosen_llr[_QUAD, np.maximum(index, 0)],
                          math.log(1.0 - p.detection_rate)).sum(axis=1)
    # the choices with too few edges for a pose: "the corners are not all among the lines"
    unposed = exists & ~keep
    null = _logsumexp(line_terms[unposed]) if unposed.any() else -math.inf
    line_terms = line_terms[keep]
    index, present, n_lines = index[keep], present[keep], n_lines[keep]
    safe = np.maximum(index, 0)
    angle = np.where(present, cand.angle[_QUAD, safe], 0.25 * math.pi)
    log_known = math.log(aspect) if known else None
    theta, chi2, logt = _solve(angle, present, p.angle_sigma_rad, log_known, p.aspect_sigma)
    dof = n_lines + known - 3
    y_r, z_r = np.tanh(0.5 * theta[:, 1]), np.tanh(0.5 * theta[:, 2])
    log_aspect = theta[:, 0] + _logcosh(0.5 * theta[:, 2]) - _logcosh(0.5 * theta[:, 1])
    score = line_terms + p.consistency_gain * dof - 0.5 * chi2
    if not known:                 # a log-normal prior against a uniform one over the range
        width = math.log(p.max_aspect / p.min_aspect)
        score = score + math.log(width / (p.aspect_spread * math.sqrt(2 * math.pi))) - \
            0.5 * ((log_aspect - math.log(p.typical_aspect)) / p.aspect_spread) ** 2
    feasible = np.isfinite(score) & (chi2 <= p.max_chi2 + 3.0 * np.maximum(dof - 1, 0)) & \
        (log_aspect >= math.log(p.min_aspect)) & (log_aspect <= math.log(p.max_aspect))
    if not feasible.any():
        return _failure(FailureReason.INCONSISTENT_CROSS_SECTION,
                        f"{len(index)} hypotheses, none consistent")
    score = np.where(feasible, score, -np.inf)
    fields = (index, y_r, z_r, log_aspect, logt, n_lines, chi2, score)
    hyps = _distinct(score, p.distinct_offset, fields)     # ungated, scores without prior
    if prior is not None:                  # the temporal gate: ruled out beyond, pulled in
        dy, dz = y_r - prior.lateral, z_r - prior.vertical
        inside = feasible & (np.abs(dy) <= prior.gate) & (np.abs(dz) <= prior.gate)
        if not inside.any():           # what the frame alone says, and how sure it is
            margin = _margin(score, hyps[0], y_r, z_r, null, p.distinct_offset)
            return Choice(None, hyps, margin, _logistic(margin), FailureReason.OUTSIDE_GATE,
                          f"best y_r {hyps[0].lateral:+.2f} z_r {hyps[0].vertical:+.2f}, "
                          f"gate {prior.gate:.2f} around y_r {prior.lateral:+.2f} "
                          f"z_r {prior.vertical:+.2f}")
        rank = np.where(inside, score - 0.5 * (dy * dy + dz * dz) / prior.sigma ** 2,
                        -np.inf)
        chosen = _distinct(rank, p.distinct_offset, fields, 1)[0]
    else:
        rank, chosen = score, hyps[0]
    margin = _margin(rank, chosen, y_r, z_r, null, p.distinct_offset)
    confidence = _logistic(margin)
    if confidence < p.min_confidence:
        others = [h for h in hyps if h is not chosen]
        alt = f"y_r {others[0].lateral:+.2f} z_r {others[0].vertical:+.2f}" if others else \
            "too few corners among the lines"
        return Choice(None, hyps, margin, confidence, FailureReason.AMBIGUOUS_CROSS_SECTION,
                      f"confidence {confidence:.2f}: y_r {chosen.lateral:+.2f} "
                      f"z_r {chosen.vertical:+.2f} or {alt}")
    return Choice(chosen, hyps, margin, confidence, None, "")


def _distinct(rank: np.ndarray, distinct: float, fields: tuple, limit: int = MAX_HYPOTHESES
              ) -> tuple[Hypothesis, ...]:
    """The best hypothesis by `rank`, then the best one whose offsets differ from every
    one taken by more than `distinct`, and so on (up to `limit`; -inf ranks never)."""
    index, y_r, z_r, log_aspect, logt, n_lines, chi2, score = fields
    rank = rank.copy()
    kept: list[int] = []
    while len(kept) < limit:
        i = int(np.argmax(rank))
        if rank[i] == -np.inf:
            break
        kept.append(i)
        rank[(np.abs(y_r - y_r[i]) <= distinct) & (np.abs(z_r - z_r[i]) <= distinct)] = -np.inf
    k = np.array(kept, np.intp)
    lt = logt[k]
    residual = ((lt[:, 2] - lt[:, 0]) - (lt[:, 3] - lt[:, 1])).tolist()
    return tuple(Hypothesis(tuple(lines), y, z, math.exp(la), r if n == 4 else None, c, sc)
                 for lines, y, z, la, r, n, c, sc in zip(
                     index[k].tolist(), y_r[k].tolist(), z_r[k].tolist(),
                     log_aspect[k].tolist(), residual, n_lines[k].tolist(), chi2[k].tolist(),
                     score[k].tolist(), strict=True))


def _margin(rank: np.ndarray, chosen: Hypothesis, y_r: np.ndarray, z_r: np.ndarray,
            null: float, distinct: float) -> float:
    """Log odds of the chosen cross-section (every hypothesis within `distinct` of it)
    against all other hypotheses and against too few corners among the lines (`null`)."""
    same = (np.abs(y_r - chosen.lateral) <= distinct) & (np.abs(z_r - chosen.vertical) <= distinct)
    return _logsumexp(rank[same]) - float(np.logaddexp(_logsumexp(rank[~same]), null))


def _logistic(margin: float) -> float:
    return 1.0 / (1.0 + math.exp(-min(max(margin, -50.0), 50.0)))


def _logsumexp(x: np.ndarray) -> float:
    finite = x[np.isfinite(x)]
    if len(finite) == 0:
        return -math.inf
    top = float(finite.max())
    return top + math.log(float(np.exp(finite - top).sum()))


_LOG2 = math.log(2.0)


def _logcosh(x: np.ndarray) -> np.ndarray:
    with np.errstate(invalid="ignore"):     # NaN from a degenerate hypothesis stays NaN
        return np.logaddexp(x, -x) - _LOG2


_SIGNS = np.array([-1.0, 1.0])
#: the design rows' outer products, flattened (4, 9)
_OUTER = np.einsum("qi,qj->qij", _ROWS, _ROWS).reshape(_NQ, 9)


def _solve(angle: np.ndarray, present: np.ndarray, sigma_rad: float,
           log_aspect: float | None, aspect_sigma: float
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Least squares of theta = (S, D_y, D_z) for every hypothesis ((C, 4) edge angles and
    presence), with the known aspect as one more observation when given. Returns (C, 3)
    theta, (C,) chi-square and the (C, 4) log slopes.

    Solved in log slope (weights (sin cos / sigma)^2, linear; two Gauss-Newton steps for the
    aspect's log cosh terms); the chi-square is taken on the angles
    (phi - atan(exp(L(theta)))), where an edge near 0 or 90 deg cannot move by degrees at
    no cost as it can in log slope."""
    sin, cos = np.sin(angle), np.cos(angle)
    logt = np.log(sin / cos)
    w = present * (sin * cos / sigma_rad) ** 2
    normal = w @ _OUTER                                           # (C, 9)
    rhs = (w * logt) @ _ROWS                                      # (C, 3)
    w_aspect = 1.0 / aspect_sigma ** 2
    if log_aspect is None:
        theta = _solve3(normal, rhs)
        f = None
    else:
        theta = np.zeros((len(angle), 3))
        theta[:, 0] = log_aspect
        for _ in range(2):          # Gauss-Newton on the aspect's log cosh terms
            g, f = _aspect_row(theta, log_aspect)
            n = normal + w_aspect * (g[:, :, None] * g[:, None, :]).reshape(-1, 9)
            r = rhs + w_aspect * g * ((g * theta).sum(axis=1) - f)[:, None]
            theta = _solve3(n, r)
        f = _aspect_row(theta, log_aspect)[1]
    pred = np.arctan(np.exp(np.clip(theta @ _ROWS.T, -30.0, 30.0)))
    resid = np.where(present, angle - pred, 0.0) / sigma_rad
    chi2 = (resid * resid).sum(axis=1)
    if f is not None:
        chi2 = chi2 + w_aspect * f * f
    return theta, chi2, logt


def _solve3(n: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Batched symmetric 3x3 solves (rows of `n` are flattened matrices) by the adjugate
    (hand-written: numpy.linalg.solve is ten times slower on many tiny systems)."""
    a, b, c, d, e, f = n[:, 0], n[:, 1], n[:, 2], n[:, 4], n[:, 5], n[:, 8]
    a11, a12, a13 = d * f - e * e, c * e - b * f, b * e - c * d
    a22, a23, a33 = a * f - c * c, b * c - a * e, a * d - b * b
    det = a * a11 + b * a12 + c * a13
    inv = np.where(np.abs(det) > 1e-12, 1.0 / np.where(det == 0, 1.0, det), np.nan)
    r0, r1, r2 = r[:, 0], r[:, 1], r[:, 2]
    out = np.empty((len(n), 3))
    out[:, 0] = (a11 * r0 + a12 * r1 + a13 * r2) * inv
    out[:, 1] = (a12 * r0 + a22 * r1 + a23 * r2) * inv
    out[:, 2] = (a13 * r0 + a23 * r1 + a33 * r2) * inv
    return out


def _aspect_row(theta: np.ndarray, log_aspect: float) -> tuple[np.ndarray, np.ndarray]:
    """The known-aspect observation f(theta) = implied log aspect - known one, and its
    gradient (C, 3)."""
    half = 0.5 * theta[:, 1:]
    f = theta[:, 0] + _logcosh(half[:, 1]) - _logcosh(half[:, 0]) - log_aspect
    g = np.empty_like(theta)
    g[:, 0] = 1.0
    g[:, 1:] = 0.5 * np.tanh(half) * _SIGNS
    return g, f


def _failure(reason: FailureReason, detail: str) -> Choice:
    return Choice(None, (), math.nan, math.nan, reason, detail)
