"""The cross-section chosen as one rectangle (vision.cross_section): consistency, the known
aspect, confidence, the temporal prior and the failure reasons."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uav_corridor.vision import FailureReason, OffsetPrior
from uav_corridor.vision.cross_section import choose
from uav_corridor.vision.params import CrossSectionParams
from uav_corridor.vision.principal import Candidates

W, H = 1.0, 1.25


def edge_angles(y: float, z: float, w: float = W, h: float = H) -> list[float]:
    """True angles of the edges (RC, RF, LC, LF) in the de-rotated image."""
    return [math.atan2(h - z, w + y), math.atan2(h + z, w + y), math.atan2(h - z, w - y),
            math.atan2(h + z, w - y)]


def raised_floor(y: float, z: float, d: float) -> list[float]:
    """Edge angles with the floor d higher (lines on both walls d above the floor)."""
    return edge_angles(y, z - d / 2, W, H - d / 2)


def lowered_ceiling(y: float, z: float, d: float) -> list[float]:
    """Edge angles with the ceiling d lower (lines on both walls d below the ceiling)."""
    return edge_angles(y, z + d / 2, W, H - d / 2)


def candidates(lines: list[list[float]], support: list[list[float]] | None = None,
               ends: list[list[float]] | None = None,
               violations: list[list[float]] | None = None) -> Candidates:
    """Candidates (4, K) from per-quadrant lists of angles (missing ones padded)."""
    k = max(len(q) for q in lines)
    angle = np.full((4, k), -1.0)
    arrays = {name: np.zeros((4, k)) for name in ("support", "ends", "violations")}
    for q, qlines in enumerate(lines):
        angle[q, :len(qlines)] = qlines
        for name, given in (("support", support), ("ends", ends),
                            ("violations", violations)):
            values = given[q] if given is not None else [1.5 if name == "support" else 0.0
                                                         for _ in qlines]
            arrays[name][q, :len(values)] = values
    usable = angle > 0
    none = np.zeros((4, k), bool)
    return Candidates(angle, np.where(usable, arrays["support"], 0.0),
                      usable.astype(float), arrays["violations"], np.zeros((4, k)),
                      arrays["ends"], np.zeros((4, k)), usable, none, none)


PARAMS = CrossSectionParams(min_confidence=0.0)


@pytest.mark.parametrize(("y", "z", "w", "h"), [(0.0, 0.0, 1.0, 1.25), (0.4, -0.3, 1.0, 1.25),
                                                (-0.7, 0.6, 1.5, 1.1), (0.8, 0.8, 0.9, 1.5)])
def test_four_consistent_edges_give_the_exact_offsets_and_aspect(y, z, w, h) -> None:
    choice = choose(candidates([[a] for a in edge_angles(y, z, w, h)]), PARAMS)
    best = choice.best
    assert (best.lateral, best.vertical) == pytest.approx((y / w, z / h), abs=1e-9)
    assert best.aspect == pytest.approx(h / w, rel=1e-9)
    assert best.residual == pytest.approx(0.0, abs=1e-9) and best.lines == (0, 0, 0, 0)
    assert choice.confidence > 0.9 and choice.reason is None


def test_a_strong_inner_line_inconsistent_with_the_others_loses_to_the_corner() -> None:
    """A door top on the right wall (stronger than the corner) would make another
    rectangle with three edges; the four consistent edges win."""
    y, z = 0.2, -0.3
    truth = edge_angles(y, z)
    door_top = math.atan2(H - 0.45 - z, W + y)           # 45 cm below the ceiling
    lines = [[door_top, truth[0]], [truth[1]], [truth[2]], [truth[3]]]
    choice = choose(candidates(lines, support=[[2.5, 1.0], [1.5], [1.5], [1.5]]), PARAMS)
    assert choice.best.lines == (1, 0, 0, 0)
    assert choice.best.vertical == pytest.approx(z / H, abs=1e-9)
    assert len(choice.hypotheses) >= 2          # the door-top rectangle was a hypothesis
    assert abs(choice.hypotheses[1].vertical - z / H) > 0.1


def test_a_line_near_90_deg_cannot_absorb_an_inconsistency() -> None:
    """In log slope a near-vertical line could move by degrees at no cost; the consistency
    is judged on the angles."""
    y, z = 0.1, 0.2
    truth = edge_angles(y, z)
    bad = [math.radians(89.5), truth[1], truth[2] + 0.3, truth[3]]
    choice = choose(candidates([[a] for a in bad]), PARAMS)
    assert choice.best is None or choice.best.lines.count(-1) == 1


def test_the_known_aspect_gives_a_pose_from_two_edges_and_rules_out_a_wrong_one() -> None:
    y, z = -0.3, 0.4
    truth = edge_angles(y, z)
    two = candidates([[truth[0]], [], [truth[2]], []])
    assert choose(two, PARAMS).reason is FailureReason.NO_PRINCIPAL_LINE   # aspect unknown
    choice = choose(two, PARAMS, aspect=H / W)
    assert (choice.best.lateral, choice.best.vertical) == pytest.approx((y / W, z / H),
                                                                        abs=1e-4)
    # lines 40 cm above the floor on both walls (and no floor corner): a consistent
    # rectangle with a raised floor, unless the aspect is known
    raised = raised_floor(y, z, 0.4)
    lines = candidates([[truth[0]], [raised[1]], [truth[2]], [raised[3]]])
    fooled = choose(lines, PARAMS).best
    assert fooled.lines == (0, 0, 0, 0) and abs(fooled.vertical - z / H) > 0.1
    with_aspect = choose(lines, PARAMS, aspect=H / W)
    assert all(h.lines != (0, 0, 0, 0) for h in with_aspect.hypotheses)   # ruled out
    # what is left are two-edge poses, the right one among them: not a confident answer
    assert any(h.vertical == pytest.approx(z / H, abs=1e-4) for h in with_aspect.hypotheses)
    assert with_aspect.confidence < 0.6


def test_inconsistent_edges_and_too_few_edges_are_reasons() -> None:
    truth = edge_angles(0.0, 0.0)
    assert choose(candidates([[truth[0]], [], [], []]), PARAMS).reason is \
        FailureReason.NO_PRINCIPAL_LINE
    # four edges, every choice of three implies an aspect outside the plausible range
    flat = [math.radians(3.0)] * 4
    choice = choose(candidates([[a] for a in flat]), PARAMS)
    assert choice.reason is FailureReason.INCONSISTENT_CROSS_SECTION and choice.best is None


def test_two_equally_supported_rectangles_are_ambiguous() -> None:
    y, z = 0.0, 0.0
    truth = edge_angles(y, z)
    lower = raised_floor(y, z, 0.7)                         # a "floor" 70 cm higher
    lines = candidates([[truth[0]], [truth[1], lower[1]], [truth[2]], [truth[3], lower[3]]],
                       support=[[1.5], [1.5, 1.5], [1.5], [1.5, 1.5]])
    loose = choose(lines, PARAMS)
    assert loose.confidence < 0.6 and loose.best is not None
    strict = choose(lines, CrossSectionParams(min_confidence=0.6))
    assert strict.best is None and strict.reason is FailureReason.AMBIGUOUS_CROSS_SECTION
    assert "or y_r" in strict.detail


def test_violations_rule_a_line_out_and_structure_ends_support_it() -> None:
    y, z = 0.25, -0.2
    truth = edge_angles(y, z)
    baseboard = raised_floor(y, z, 0.1)[1]
    lines = [[truth[0]], [baseboard, truth[1]], [truth[2]], [truth[3]]]
    refuted = candidates(lines, violations=[[0], [3, 0], [0], [0]],
                         support=[[1.5], [1.6, 1.2], [1.5], [1.5]])
    assert choose(refuted, PARAMS).best.lines[1] == 1
    ended = candidates(lines, ends=[[0], [0, 4], [0], [0]],
                       support=[[1.5], [1.3, 1.2], [1.5], [1.5]])
    assert choose(ended, PARAMS).best.lines[1] == 1


def test_the_prior_gates_the_hypotheses() -> None:
    y, z = 0.2, 0.1
    truth = edge_angles(y, z)
    light = lowered_ceiling(y, z, 0.5)          # strong lines 50 cm below the ceiling
    lines = candidates([[light[0], truth[0]], [truth[1]], [light[2], truth[2]], [truth[3]]],
                       support=[[2.5, 0.8], [1.5], [2.5, 0.8], [1.5]])
    free = choose(lines, PARAMS)
    assert abs(free.best.vertical - z / H) > 0.1             # fooled without the prior
    near = OffsetPrior(y / W, z / H, sigma=0.05, gate=0.1)
    gated = choose(lines, PARAMS, prior=near)
    assert gated.best.vertical == pytest.approx(z / H, abs=1e-6)
    assert abs(gated.hypotheses[0].vertical - z / H) > 0.1    # the ungated best is reported
    far = OffsetPrior(-0.8, -0.8, sigma=0.05, gate=0.1)
    outside = choose(lines, PARAMS, prior=far)
    assert outside.best is None and outside.reason is FailureReason.OUTSIDE_GATE
