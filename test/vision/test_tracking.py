"""The temporal gate (vision.tracking.OffsetTracker): start, gate, velocity, reset."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from uav_corridor.vision import CorridorResult, FailureReason
from uav_corridor.vision.tracking import OffsetTracker, TrackingParams, TrackStatus


def result(y: float | None, z: float | None, confidence: float = 0.99,
           hypotheses: tuple = (), score: float = 5.0) -> CorridorResult:
    ok = y is not None
    empty = np.zeros((0, 4))
    return CorridorResult(
        ok=ok, reason=None if ok else FailureReason.OUTSIDE_GATE, detail="", rotation=None,
        vanishing_point=None, lateral=y, vertical=z, y_m=None, z_m=None,
        principal_lines=(None,) * 4, pose_residual=None, segments=empty,
        labels=np.zeros(0, np.int8), support=np.zeros(0, np.int8), inliers=(0, 0, 0),
        residuals_rad=(0.0, 0.0, 0.0), timings_ms={}, confidence=confidence if ok else None,
        hypotheses=hypotheses or (((y, z, score),) if ok else ()), score=score if ok else None)


def test_a_track_starts_only_from_a_confident_estimate() -> None:
    tracker = OffsetTracker()
    assert tracker.prior(0.0) is None
    assert tracker.update(result(0.1, 0.2, confidence=0.7), 0.0).status is TrackStatus.LOST
    assert tracker.update(result(None, None), 0.1).status is TrackStatus.LOST
    state = tracker.update(result(0.1, 0.2), 0.2)
    assert state.status is TrackStatus.STARTED and (state.lateral, state.vertical) == (0.1, 0.2)
    prior = tracker.prior(0.3)
    assert (prior.lateral, prior.vertical) == pytest.approx((0.1, 0.2))
    p = tracker.params
    assert prior.gate == pytest.approx(p.gate + 0.1 * p.gate_growth_per_s)


def test_the_prediction_follows_the_velocity() -> None:
    tracker = OffsetTracker(TrackingParams(velocity_gain=1.0))
    tracker.update(result(0.0, 0.0), 0.0)
    tracker.update(result(0.05, -0.02), 0.1, tracker.prior(0.1))
    prior = tracker.prior(0.2)
    assert (prior.lateral, prior.vertical) == pytest.approx((0.1, -0.04))
    fast = OffsetTracker(TrackingParams(velocity_gain=1.0, max_speed_per_s=0.2))
    fast.update(result(0.0, 0.0), 0.0)
    fast.update(result(0.3, 0.0), 0.1, fast.prior(0.1))
    assert fast.prior(1.1).lateral == pytest.approx(0.3 + 0.2)      # clipped speed


def test_misses_coast_then_lose_the_track_cleanly() -> None:
    tracker = OffsetTracker(TrackingParams(max_misses=3, max_gap_s=10.0))
    tracker.update(result(0.1, 0.1), 0.0)
    statuses = [tracker.update(result(None, None), 0.1 * k, tracker.prior(0.1 * k)).status
                for k in range(1, 4)]
    assert statuses == [TrackStatus.COASTING, TrackStatus.COASTING, TrackStatus.RESET]
    assert tracker.prior(0.5) is None and tracker.resets == 1
    assert tracker.update(result(-0.4, 0.3), 0.6).status is TrackStatus.STARTED
    assert tracker.prior(0.6).lateral == pytest.approx(-0.4)       # no stale velocity


def test_a_long_gap_loses_the_track() -> None:
    tracker = OffsetTracker(TrackingParams(max_gap_s=0.5))
    tracker.update(result(0.1, 0.1), 0.0)
    assert tracker.update(result(None, None), 0.7).status is TrackStatus.RESET


def test_repeated_contradictions_reset_a_wrong_track() -> None:
    """The best ungated hypothesis keeps beating the gated choice by far: the track was the
    mistake."""
    p = TrackingParams(max_contradictions=2, reset_margin=3.0)
    tracker = OffsetTracker(p)
    tracker.update(result(0.5, 0.5), 0.0)
    for k in (1, 2):
        prior = tracker.prior(0.1 * k)
        gated = result(0.5, 0.5, score=1.0, hypotheses=((-0.3, 0.0, 9.0), (0.5, 0.5, 1.0)))
        state = tracker.update(gated, 0.1 * k, prior)
    assert state.status is TrackStatus.RESET
    mild = OffsetTracker(p)
    mild.update(result(0.5, 0.5), 0.0)
    for k in (1, 2):
        prior = mild.prior(0.1 * k)
        state = mild.update(result(0.5, 0.5, score=8.0,
                                   hypotheses=((-0.3, 0.0, 9.0), (0.5, 0.5, 8.0))),
                            0.1 * k, prior)
    assert state.status is TrackStatus.TRACKING


def test_disabled_gives_no_prior() -> None:
    tracker = OffsetTracker(dataclasses.replace(TrackingParams(), enabled=False))
    assert tracker.update(result(0.1, 0.1), 0.0).status is TrackStatus.LOST
    assert tracker.prior(0.1) is None


def test_frames_that_keep_disagreeing_confidently_reset_the_track() -> None:
    """Frames alternating between one in the gate and a confident one outside it (nothing of
    the latter's in the gate): the track is lost once 3 of the last 6 contradict it."""
    tracker = OffsetTracker(TrackingParams(max_contradictions=3, contradiction_window=6,
                                           max_misses=100))
    tracker.update(result(0.5, 0.5), 0.0)
    statuses = []
    for k in range(1, 7):
        prior = tracker.prior(0.1 * k)
        if k % 2:
            frame = result(None, None, hypotheses=((-0.3, 0.0, 9.0),))
            frame = dataclasses.replace(frame, confidence=0.95)
        else:
            frame = result(0.5, 0.5)
        statuses.append(tracker.update(frame, 0.1 * k, prior).status)
    assert statuses[:4] == [TrackStatus.COASTING, TrackStatus.TRACKING,
                            TrackStatus.COASTING, TrackStatus.TRACKING]
    assert statuses[4] is TrackStatus.RESET
    unsure = OffsetTracker(TrackingParams(max_contradictions=3, max_misses=100))
    unsure.update(result(0.5, 0.5), 0.0)
    for k in range(1, 7):                 # the same, but the frames alone are not sure
        prior = unsure.prior(0.1 * k)
        frame = dataclasses.replace(result(None, None, hypotheses=((-0.3, 0.0, 9.0),)),
                                    confidence=0.5)
        state = unsure.update(frame if k % 2 else result(0.5, 0.5), 0.1 * k, prior)
    assert state.status is TrackStatus.TRACKING
