"""The estimator's bookkeeping: what each kind of bad or unusual measurement does."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from uav_corridor.common.corridor import CorridorParams
from uav_corridor.common.measurements import CorridorOffsetMeasurement, PoseMeasurement
from uav_corridor.estimation.estimator import (
    BodyOffsetConfig,
    EstimatorConfig,
    VelocityEstimator,
    VisionFusionConfig,
)
from uav_corridor.estimation.types import EstimatorConfigError, Event, InvalidMeasurementError

LEVEL = np.array([0.0, 0.0, 0.0, 1.0])
VELOCITY = np.array([1.0, 0.5, -0.2])


def pose(t: float, position: np.ndarray | None = None,
         quat: np.ndarray = LEVEL) -> PoseMeasurement:
    return PoseMeasurement(t, VELOCITY * t if position is None else position, quat)


def fed(method: str = "kalman", until_s: float = 1.0, **overrides: object
        ) -> VelocityEstimator:
    est = VelocityEstimator(EstimatorConfig(method=method, **overrides))
    for t in np.arange(0.0, until_s, 0.01):
        est.add_pose(pose(float(t)))
    return est


@pytest.mark.parametrize("method", ["kalman", "observer"])
def test_first_pose_initialises_then_updates(method: str) -> None:
    est = VelocityEstimator(EstimatorConfig(method=method))
    first = est.add_pose(pose(0.0))
    assert first.event is Event.INITIALISED
    assert first.estimate is not None and first.estimate.stamp_s == 0.0
    second = est.add_pose(pose(0.01))
    assert second.event is Event.UPDATED
    assert second.estimate is not None and second.estimate.stamp_s == 0.01


@pytest.mark.parametrize("method", ["kalman", "observer"])
def test_duplicate_and_slightly_older_stamps_are_dropped(method: str) -> None:
    est = fed(method)
    before = est.estimate()
    assert est.add_pose(pose(0.99)).event is Event.DUPLICATE
    assert est.add_pose(pose(0.95)).event is Event.OUT_OF_ORDER
    after = est.estimate()
    assert after.stamp_s == before.stamp_s
    np.testing.assert_array_equal(after.velocity_m_s, before.velocity_m_s)


@pytest.mark.parametrize("method", ["kalman", "observer"])
def test_time_going_back_far_resets(method: str) -> None:
    est = fed(method)
    step = est.add_pose(pose(0.2, np.array([5.0, 5.0, 1.0])))
    assert step.event is Event.RESET_TIME_BACKWARDS
    assert step.estimate is not None
    np.testing.assert_array_equal(step.estimate.position_m, [5.0, 5.0, 1.0])
    np.testing.assert_array_equal(step.estimate.velocity_m_s, 0.0)


@pytest.mark.parametrize("method", ["kalman", "observer"])
def test_short_gaps_are_predicted_through_long_ones_reinitialise(method: str) -> None:
    est = fed(method)
    short = est.add_pose(pose(1.4))  # 0.41 s < max_gap_s 0.5
    assert short.event is Event.UPDATED
    assert short.estimate is not None
    np.testing.assert_allclose(short.estimate.velocity_m_s, VELOCITY, atol=0.02)
    long = est.add_pose(pose(1.95))
    assert long.event is Event.REINITIALISED_GAP
    assert long.estimate is not None
    np.testing.assert_array_equal(long.estimate.velocity_m_s, 0.0)


@pytest.mark.parametrize("method", ["kalman", "observer"])
def test_predictions_extrapolate_without_changing_the_filter(method: str) -> None:
    est = fed(method)
    last = est.estimate()
    ahead = est.predicted(last.stamp_s + 0.3)
    assert ahead is not None and ahead.stamp_s == pytest.approx(last.stamp_s + 0.3)
    np.testing.assert_allclose(ahead.position_m, last.position_m + 0.3 * VELOCITY, atol=0.01)
    np.testing.assert_allclose(est.estimate().position_m, last.position_m)  # untouched
    assert est.estimate().stamp_s == last.stamp_s
    assert est.predicted(last.stamp_s) is None  # not after the estimate
    assert est.predicted(last.stamp_s + 0.51) is None  # beyond max_gap_s
    assert est.add_pose(pose(last.stamp_s + 0.01)).event is Event.UPDATED  # as if no peek
    assert VelocityEstimator().predicted(1.0) is None  # before the first pose


@pytest.mark.parametrize("bad", [
    pose(1.0, np.array([np.nan, 0.0, 0.0])), pose(1.0, quat=np.array([0.0, np.inf, 0.0, 1.0])),
    pose(float("nan")), pose(1.0, quat=np.zeros(4))])
def test_non_finite_or_degenerate_poses_raise_and_change_nothing(bad: PoseMeasurement) -> None:
    est = fed()
    before = est.estimate()
    with pytest.raises(InvalidMeasurementError, match=r"non-finite|norm"):
        est.add_pose(bad)
    assert est.estimate().stamp_s == before.stamp_s


@pytest.mark.parametrize("method", ["kalman", "observer"])
def test_jumps_are_rejected_until_they_persist(method: str) -> None:
    est = fed(method, max_rejections=3)
    jumped = np.array([3.0, 0.0, 0.0])
    events = [est.add_pose(pose(1.0 + 0.01 * i, VELOCITY * 1.0 + jumped)).event
              for i in range(3)]
    assert events == [Event.REJECTED_JUMP, Event.REJECTED_JUMP, Event.REINITIALISED_JUMP]
    np.testing.assert_allclose(est.estimate().position_m, VELOCITY + jumped)
    # a single outlier in a good stream is dropped and the next good pose is used
    est = fed(method, max_rejections=3)
    assert est.add_pose(pose(1.0, VELOCITY + jumped)).event is Event.REJECTED_JUMP
    assert est.add_pose(pose(1.01)).event is Event.UPDATED
    np.testing.assert_allclose(est.estimate().velocity_m_s, VELOCITY, atol=0.02)


def test_body_offset_moves_the_pose_to_base_link() -> None:
    yaw90 = Rotation.from_euler("z", 90, degrees=True)
    body = BodyOffsetConfig(translation_m=(0.1, 0.0, -0.05),
                            rotation_xyzw=tuple(Rotation.from_euler("x", 180, degrees=True)
                                                .as_quat()))
    est = VelocityEstimator(EstimatorConfig(body=body))
    step = est.add_pose(pose(0.0, np.array([1.0, 2.0, 3.0]), yaw90.as_quat()))
    assert step.estimate is not None
    np.testing.assert_allclose(step.estimate.position_m, [1.0, 2.1, 2.95])
    expected = (yaw90 * Rotation.from_euler("x", 180, degrees=True)).as_quat()
    assert abs(float(np.dot(step.estimate.orientation_xyzw, expected))) == pytest.approx(1.0)


@pytest.mark.parametrize("body", [dict(translation_m=(0.0, 0.0)),
                                  dict(rotation_xyzw=(0.0, 0.0, 0.0, 2.0))])
def test_bad_body_offset_is_a_config_error(body: dict) -> None:
    with pytest.raises(EstimatorConfigError, match="body"):
        BodyOffsetConfig(**body)


def vision_estimator(**vision: object) -> VelocityEstimator:
    corridor = CorridorParams(origin_m=(4.0, 1.0, 1.25), yaw_rad=math.pi / 2, width_m=2.0,
                              height_m=2.5)
    config = EstimatorConfig(vision=VisionFusionConfig(enabled=True, corridor=corridor,
                                                       **vision))
    return VelocityEstimator(config)


def test_vision_needs_kalman_and_must_be_enabled() -> None:
    with pytest.raises(EstimatorConfigError, match="kalman"):
        VelocityEstimator(EstimatorConfig(method="observer",
                                          vision=VisionFusionConfig(enabled=True)))
    with pytest.raises(EstimatorConfigError, match="disabled"):
        VelocityEstimator().add_corridor_offset(CorridorOffsetMeasurement(0.0, 0.0, 0.0))


def test_vision_offsets_keep_lateral_and_vertical_position_without_mocap() -> None:
    est = vision_estimator()
    # corridor along world +y from (4, 1, 1.25): its y axis (left) is world -x
    here = np.array([4.0, 2.0, 1.25])
    for t in np.arange(0.0, 0.5, 0.01):
        est.add_pose(pose(float(t), here))
    assert est.add_corridor_offset(CorridorOffsetMeasurement(0.4, 0.0, 0.0)).estimate is None
    # mocap lost; the vehicle drifts 0.5 m to world -x (corridor left: y_r = +0.5) and up 0.25
    steps = []
    for i, t in enumerate(np.arange(0.6, 2.0, 1 / 30)):
        frac = min(1.0, i / 20)
        steps.append(est.add_corridor_offset(CorridorOffsetMeasurement(
            float(t), 0.5 * frac, 0.2 * frac)))
    assert all(s.event is Event.VISION_FUSED for s in steps)
    final = steps[-1].estimate
    assert final is not None and final.stamp_s == pytest.approx(1.9667, abs=1e-3)
    np.testing.assert_allclose(final.position_m[[0, 2]], [3.5, 1.5], atol=0.03)
    # along the corridor (world y) nothing was measured: its uncertainty grew
    assert final.position_cov[1, 1] > 100 * final.position_cov[0, 0]


@pytest.mark.parametrize(("offset", "event"), [
    (CorridorOffsetMeasurement(0.45, 1.5, 0.0), Event.VISION_REJECTED),  # 1.5 m off
    (CorridorOffsetMeasurement(-1.0, 0.0, 0.0), Event.VISION_STALE)])  # far older than poses
def test_vision_outliers_and_stale_offsets_are_dropped(offset: CorridorOffsetMeasurement,
                                                       event: Event) -> None:
    est = vision_estimator()
    for t in np.arange(0.0, 0.5, 0.01):
        est.add_pose(pose(float(t), np.array([4.0, 2.0, 1.25])))
    before = est.estimate().position_m
    assert est.add_corridor_offset(offset).event is event
    np.testing.assert_array_equal(est.estimate().position_m, before)


def test_vision_before_any_pose_and_nan_offsets() -> None:
    est = vision_estimator()
    assert est.add_corridor_offset(CorridorOffsetMeasurement(0.0, 0.1, 0.1)).event \
        is Event.VISION_STALE
    with pytest.raises(InvalidMeasurementError, match="non-finite"):
        est.add_corridor_offset(CorridorOffsetMeasurement(0.0, float("nan"), 0.1))
    with pytest.raises(InvalidMeasurementError, match="outside"):
        est.add_corridor_offset(CorridorOffsetMeasurement(0.0, 3.0, 0.1))
