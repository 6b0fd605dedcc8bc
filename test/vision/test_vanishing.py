"""RANSAC vanishing directions, the joint refinement on SO(3) and the corridor axes."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from uav_corridor.common.camera_model import CameraModel
from uav_corridor.vision import Axis, ClassifyParams, FailureReason, RansacParams
from uav_corridor.vision.classify import classify
from uav_corridor.vision.synthetic import rotation_from_attitude
from uav_corridor.vision.validation import rotation_error_deg
from uav_corridor.vision.vanishing import (
    ManhattanSearch,
    _solve3,
    corridor_axes,
    plane_normals,
)

CAMERA = CameraModel(200.0, 200.0, 159.5, 119.5, 320, 240)


def scene_segments(rotation: np.ndarray, per_axis: tuple[int, int, int], seed: int,
                   noise_px: float = 0.3, outliers: int = 0) -> np.ndarray:
    """Pixel segments of 3-D segments along the corridor axes (columns of R_c_from_k),
    placed at random in front of the camera, with end-point noise and random outliers."""
    rng = np.random.default_rng(seed)
    out = []
    for axis, count in enumerate(per_axis):
        made = 0
        while made < count:
            depth = rng.uniform(2.0, 12.0)
            centre = np.array([rng.uniform(-0.7, 0.7) * depth, rng.uniform(-0.55, 0.55) * depth,
                               depth])
            half = 0.5 * rng.uniform(0.6, 2.5) * rotation[:, axis]
            ends = np.array([centre - half, centre + half])
            if ends[:, 2].min() < 0.5:
                continue
            px = CAMERA.project(ends)
            if not (np.all(px >= 0) and np.all(px[:, 0] <= 319) and np.all(px[:, 1] <= 239)):
                continue
            if np.hypot(*(px[1] - px[0])) < 15:
                continue
            out.append(px.ravel() + rng.normal(0.0, noise_px, 4))
            made += 1
    for _ in range(outliers):
        p = rng.uniform((0, 0), (319, 239))
        a = rng.uniform(0, math.pi)
        out.append(np.r_[p, p + 40 * np.array([math.cos(a), math.sin(a)])])
    return np.array(out)


def fit(lines: np.ndarray, params: RansacParams | None = None):
    normalised = np.empty_like(lines)
    normalised[:, 0::2] = (lines[:, 0::2] - CAMERA.cx) / CAMERA.fx
    normalised[:, 1::2] = (lines[:, 1::2] - CAMERA.cy) / CAMERA.fy
    labels, _ = classify(lines, ClassifyParams())
    length = np.hypot(*(lines[:, 2:] - lines[:, :2]).T)
    return ManhattanSearch(params or RansacParams()).fit(plane_normals(normalised), length,
                                                         labels)


def test_plane_normals_are_unit_and_contain_both_end_points() -> None:
    rng = np.random.default_rng(0)
    pts = rng.uniform(-1, 1, (50, 4))
    n = plane_normals(pts)
    assert np.allclose(np.linalg.norm(n, axis=1), 1.0)
    for p in (pts[:, :2], pts[:, 2:]):
        assert np.allclose(np.einsum("ij,ij->i", n, np.column_stack((p, np.ones(50)))), 0.0)


ATTITUDES_DEG = [(0, 0, 0), (0, 0, 30), (0, 0, -30), (20, 0, 0), (-20, 20, 10),
                 (10, -20, -25), (-15, 15, 28), (20, -20, -30)]


@pytest.mark.parametrize(("roll", "pitch", "yaw"), ATTITUDES_DEG)
def test_manhattan_frame_is_recovered_whatever_the_attitude(roll: float, pitch: float,
                                                            yaw: float) -> None:
    truth = rotation_from_attitude(*np.radians([roll, pitch, yaw]))
    result = fit(scene_segments(truth, (25, 15, 20), seed=abs(int(roll * 7 + pitch * 3 + yaw))))
    assert result.rotation is not None and result.reason is None
    assert rotation_error_deg(result.rotation, truth) < 0.3
    assert np.isclose(np.linalg.det(result.rotation), 1.0)
    assert result.inliers[Axis.AHEAD] >= 20 and result.inliers[Axis.UP] >= 15
    assert all(0 < r < RansacParams().inlier_threshold_rad for r in result.residuals_rad)


def test_outliers_do_not_move_the_frame() -> None:
    truth = rotation_from_attitude(*np.radians([5, -8, 12]))
    lines = scene_segments(truth, (30, 10, 20), seed=3, outliers=30)
    result = fit(lines)
    assert rotation_error_deg(result.rotation, truth) < 0.5
    assert np.count_nonzero(result.support[-30:] == Axis.NONE) >= 20


def test_few_vertical_segments_use_the_unguided_hypotheses() -> None:
    truth = rotation_from_attitude(*np.radians([3, 4, -10]))
    result = fit(scene_segments(truth, (25, 20, 1), seed=5))
    assert result.rotation is not None
    assert rotation_error_deg(result.rotation, truth) < 0.5


def test_no_lines_ahead_means_no_finite_vp() -> None:
    truth = rotation_from_attitude(0.0, 0.0, 0.0)
    result = fit(scene_segments(truth, (0, 20, 20), seed=6))
    assert result.rotation is not None
    assert result.reason is FailureReason.NO_FINITE_VP and "converge ahead" in result.detail


def test_parallel_segments_are_degenerate() -> None:
    truth = rotation_from_attitude(0.0, 0.0, 0.0)
    result = fit(scene_segments(truth, (0, 0, 30), seed=7))
    assert result.rotation is None
    assert result.reason in (FailureReason.NO_HYPOTHESIS, FailureReason.DEGENERATE_GEOMETRY)


def test_random_segments_have_no_manhattan_frame() -> None:
    rng = np.random.default_rng(8)
    p = rng.uniform((0, 0), (319, 239), (60, 2))
    a = rng.uniform(0, math.pi, 60)
    lines = np.hstack((p, p + 30 * np.column_stack((np.cos(a), np.sin(a)))))
    result = fit(lines)
    assert result.rotation is None and result.reason is FailureReason.NO_MANHATTAN_FRAME


def test_same_seed_same_frame_and_seed_changes_sampling() -> None:
    truth = rotation_from_attitude(*np.radians([2, 3, 4]))
    lines = scene_segments(truth, (20, 10, 15), seed=9, outliers=15)
    a, b = fit(lines), fit(lines)
    assert np.array_equal(a.rotation, b.rotation)
    other = ManhattanSearch(RansacParams(seed=5))
    assert not np.array_equal(other._draws, ManhattanSearch(RansacParams())._draws)


@pytest.mark.parametrize("seed", range(4))
def test_corridor_axes_orders_and_signs_any_column_permutation(seed: int) -> None:
    truth = rotation_from_attitude(*np.radians(np.random.default_rng(seed).uniform(
        (-20, -20, -30), (20, 20, 30))))
    perm = np.random.default_rng(seed + 10).permutation(3)
    signs = np.random.default_rng(seed + 20).choice([-1.0, 1.0], 3)
    frame = truth[:, perm] * signs
    assert np.allclose(corridor_axes(frame), truth, atol=1e-12)


def test_refinement_converges_from_a_perturbed_frame() -> None:
    truth = rotation_from_attitude(*np.radians([4, -6, 9]))
    lines = scene_segments(truth, (25, 15, 20), seed=11, noise_px=0.0)
    normalised = np.column_stack(((lines[:, 0::2] - CAMERA.cx) / CAMERA.fx,
                                  (lines[:, 1::2] - CAMERA.cy) / CAMERA.fy))[:, [0, 2, 1, 3]]
    normals = plane_normals(normalised)
    start = Rotation.from_rotvec(np.radians([0.4, -0.3, 0.5])).as_matrix() @ truth
    search = ManhattanSearch(RansacParams(inlier_threshold_rad=0.05))
    refined = search.refine(normals, np.ones(len(normals)), start, 6)
    assert rotation_error_deg(start, truth) > 0.5
    assert rotation_error_deg(refined, truth) < 1e-4


@settings(max_examples=80, deadline=None)
@given(st.lists(st.floats(-10, 10), min_size=9, max_size=9), st.lists(st.floats(-5, 5),
                                                                     min_size=3, max_size=3))
def test_solve3_matches_numpy_on_symmetric_positive_definite_systems(
        entries: list[float], grad: list[float]) -> None:
    a = np.array(entries).reshape(3, 3)
    h = a @ a.T + np.eye(3)
    delta = _solve3(h.tolist(), grad)
    assert delta is not None
    assert np.allclose(h @ np.array(delta), -np.array(grad), atol=1e-6 * (1 + np.abs(h).max()))
