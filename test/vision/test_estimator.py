"""CorridorEstimator end to end: staged API, accuracy on renders, bad input, lens model."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uav_corridor.common.camera_model import CameraModel
from uav_corridor.vision import (
    CorridorEstimator,
    EstimatorParams,
    FailureReason,
    InvalidImageError,
    InvalidSegmentsError,
    Quadrant,
    SegmentClass,
    SegmentSet,
)
from uav_corridor.vision.synthetic import render_corridor
from uav_corridor.vision.validation import rotation_error_deg

POSES = [  # y_m, z_m, roll, pitch, yaw (rad)
    (0.0, 0.0, 0.0, 0.0, 0.0),
    (0.45, -0.3, 0.05, -0.1, 0.15),
    (-0.6, 0.5, -0.12, 0.08, -0.2),
]


@pytest.mark.parametrize("pose", POSES)
def test_estimate_matches_the_truth(render, estimator: CorridorEstimator, pose: tuple) -> None:
    y, z, roll, pitch, yaw = pose
    frame = render(y, z, roll, pitch, yaw)
    result = estimator.estimate(frame.image)
    assert result.ok, result.reason
    assert rotation_error_deg(result.rotation, frame.rotation) < 0.5
    assert math.dist(result.vanishing_point, frame.vanishing_point) < 2.0
    assert result.lateral == pytest.approx(frame.lateral, abs=0.05)
    assert result.vertical == pytest.approx(frame.vertical, abs=0.05)
    assert all(line is not None for line in result.principal_lines)
    assert [line.quadrant for line in result.principal_lines] == list(Quadrant)
    assert result.y_m is None and result.z_m is None
    assert set(result.timings_ms) >= {"detect", "classify", "vanishing_points",
                                      "principal_lines", "pose", "total"}
    assert result.segments.shape == (result.n_segments, 4)
    assert result.labels.shape == result.support.shape == (result.n_segments,)


def test_estimate_is_the_two_stages_composed(render, estimator: CorridorEstimator) -> None:
    frame = render(0.3, -0.2, 0.0, 0.05, 0.1)
    whole = estimator.estimate(frame.image)
    first = estimator.estimate_rotation(frame.image)
    second = estimator.estimate_pose(first.segment_set, first.vanishing_point, first.rotation)
    assert first.ok and second.ok
    assert np.array_equal(whole.rotation, first.rotation)
    assert whole.vanishing_point == first.vanishing_point
    assert (second.lateral, second.vertical) == (whole.lateral, whole.vertical)
    assert np.array_equal(second.support, first.support)
    assert second.inliers == first.inliers
    assert second.residuals_rad == pytest.approx(first.residuals_rad, rel=1e-12)
    # stage 2 uses stage 1's support as given: without it, nothing supports the corridor
    unsupported = SegmentSet(first.segments, first.labels,
                             np.full(first.n_segments, -1, np.int8))
    blind = estimator.estimate_pose(unsupported, first.vanishing_point, first.rotation)
    assert not blind.ok and blind.reason is FailureReason.NO_PRINCIPAL_LINE


def test_results_are_deterministic(render, camera: CameraModel) -> None:
    frame = render(0.2, 0.1, 0.0, 0.0, -0.1)
    a = CorridorEstimator(camera).estimate(frame.image)
    b = CorridorEstimator(camera).estimate(frame.image)
    assert np.array_equal(a.rotation, b.rotation) and a.lateral == b.lateral


def test_metric_offsets_when_the_corridor_size_is_given(render, camera: CameraModel) -> None:
    frame = render(0.4, -0.25)
    params = EstimatorParams(corridor_width_m=2.0, corridor_height_m=2.5)
    result = CorridorEstimator(camera, params).estimate(frame.image)
    assert result.y_m == pytest.approx(0.4, abs=0.05)
    assert result.z_m == pytest.approx(-0.25, abs=0.07)
    assert result.y_m == pytest.approx(result.lateral * 1.0)


@pytest.mark.parametrize("detector", ["edlines", "lsd"])
def test_both_detectors_estimate_the_rotation(render, camera: CameraModel,
                                              detector: str) -> None:
    from uav_corridor.vision import SegmentParams

    frame = render(0.1, 0.1, 0.0, 0.0, 0.1)
    est = CorridorEstimator(camera, EstimatorParams(segments=SegmentParams(detector=detector)))
    result = est.estimate_rotation(frame.image)
    assert result.ok and rotation_error_deg(result.rotation, frame.rotation) < 0.5
    assert set(np.unique(result.labels)) <= {c.value for c in SegmentClass}


def test_lens_distortion_is_honoured() -> None:
    camera = CameraModel(200.0, 200.0, 159.5, 119.5, 320, 240, (-0.28, 0.08, 0.0, 0.0, 0.0))
    frame = render_corridor(camera, y_m=0.3, z_m=-0.2, yaw_rad=0.12, noise="low")
    with_lens = CorridorEstimator(camera).estimate(frame.image)
    pinhole = CameraModel(200.0, 200.0, 159.5, 119.5, 320, 240)
    without = CorridorEstimator(pinhole).estimate(frame.image)
    assert with_lens.ok, with_lens.reason
    err_with = rotation_error_deg(with_lens.rotation, frame.rotation)
    assert err_with < 0.4
    assert with_lens.lateral == pytest.approx(frame.lateral, abs=0.02)
    # ignoring the lens bends the edges: clearly worse rotation and offsets
    assert rotation_error_deg(without.rotation, frame.rotation) > 2 * err_with
    assert abs(without.lateral - frame.lateral) > 2 * abs(with_lens.lateral - frame.lateral)


@pytest.mark.parametrize(("image", "match"), [
    (None, "None"), (np.zeros((240, 320), np.uint16), "8-bit"),
    (np.zeros((240, 320, 4), np.uint8), "4-channel"), (np.zeros((0, 0), np.uint8), "empty"),
    (np.zeros((480, 640), np.uint8), "camera model is 320x240"), ("image.png", "numpy"),
])
def test_programming_errors_raise_value_errors(estimator: CorridorEstimator, image: object,
                                               match: str) -> None:
    with pytest.raises(InvalidImageError, match=match):
        estimator.estimate(image)


def _noise(seed: int, blur: float) -> np.ndarray:
    import cv2

    img = np.random.default_rng(seed).integers(0, 256, (240, 320), dtype=np.uint8)
    return cv2.GaussianBlur(img, (0, 0), blur) if blur else img


@pytest.mark.parametrize(("make", "reason"), [
    (lambda: np.full((240, 320), 127, np.uint8), "too few segments"),
    (lambda: np.full((240, 320, 3), 30, np.uint8), "too few segments"),
    (lambda: _noise(0, 0.0), "too few segments"),
    (lambda: _noise(1, 1.5), "no Manhattan frame"),
    (lambda: _noise(2, 2.0), "no Manhattan frame"),
])
def test_images_without_a_corridor_are_not_ok(estimator: CorridorEstimator, make,
                                              reason: str) -> None:
    result = estimator.estimate(make())
    assert not result.ok and result.reason is FailureReason(reason)
    assert result.failure.startswith(reason) and result.detail
    assert result.lateral is None and result.principal_lines == (None,) * 4


def test_many_noise_images_never_give_a_pose(estimator: CorridorEstimator) -> None:
    assert not any(estimator.estimate(_noise(s, (0.0, 1.0, 2.0, 3.0)[s % 4])).ok
                   for s in range(10, 50))


def test_tiny_image_is_reported_not_raised() -> None:
    est = CorridorEstimator(CameraModel(20.0, 20.0, 9.5, 9.5, 20, 20))
    result = est.estimate(np.zeros((20, 20), np.uint8))
    assert not result.ok and result.reason is FailureReason.IMAGE_TOO_SMALL
    assert result.failure == "image too small (20x20, min side 32 px)"


@pytest.mark.parametrize("bad", [
    dict(fx=float("nan")), dict(fx=-1.0), dict(fy=0.0), dict(cx=float("inf")),
])
def test_bad_intrinsics_are_rejected(bad: dict) -> None:
    values = dict(fx=200.0, fy=200.0, cx=159.5, cy=119.5) | bad
    with pytest.raises(ValueError, match=r"finite|positive"):
        CameraModel(values["fx"], values["fy"], values["cx"], values["cy"], 320, 240)


def test_estimator_rejects_bad_params_and_camera(camera: CameraModel) -> None:
    from uav_corridor.vision import RansacParams

    with pytest.raises(ValueError, match="iterations"):
        CorridorEstimator(camera, EstimatorParams(ransac=RansacParams(iterations=0)))
    with pytest.raises(TypeError, match="CameraModel"):
        CorridorEstimator("camera.yaml")


def test_estimate_pose_input_checks(render, estimator: CorridorEstimator) -> None:
    first = estimator.estimate_rotation(render().image)
    seg, lab, sup = first.segments, first.labels, first.support
    vp, rot = first.vanishing_point, first.rotation
    sets = first.segment_set
    with pytest.raises(InvalidSegmentsError, match=r"must be \(N, 4\)"):
        SegmentSet(seg[:, :3], lab, sup)
    with pytest.raises(InvalidSegmentsError, match="SegmentSet"):
        estimator.estimate_pose(seg, vp, rot)
    with pytest.raises(InvalidSegmentsError, match="non-finite"):
        estimator.estimate_pose(SegmentSet(np.where(seg > 100, np.nan, seg), lab, sup), vp,
                                rot)
    with pytest.raises(InvalidSegmentsError, match="must be"):
        SegmentSet(seg, lab[:-1], sup)
    with pytest.raises(InvalidSegmentsError, match=r"labels must be integers in 0\.\.2"):
        estimator.estimate_pose(SegmentSet(seg, lab + 5, sup), vp, rot)
    with pytest.raises(InvalidSegmentsError, match=r"support must be integers in -1\.\.2"):
        estimator.estimate_pose(SegmentSet(seg, lab, sup + 3), vp, rot)
    with pytest.raises(InvalidSegmentsError, match="proper rotation"):
        estimator.estimate_pose(sets, vp, rot * 2.0)
    with pytest.raises(InvalidSegmentsError, match="proper rotation"):
        estimator.estimate_pose(sets, vp, -rot)
    no_vp = estimator.estimate_pose(sets, None, rot)
    assert not no_vp.ok and no_vp.reason is FailureReason.NO_FINITE_VP
    assert estimator.estimate_pose(sets, vp, None).reason is FailureReason.NO_ROTATION
    empty = estimator.estimate_pose(SegmentSet(np.zeros((0, 4)), np.zeros(0, np.int8),
                                               np.zeros(0, np.int8)), vp, rot)
    assert not empty.ok and empty.reason is FailureReason.NO_PRINCIPAL_LINE
