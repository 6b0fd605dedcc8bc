"""The observer on the camera alone: the corridor pose from /vision/odometry (y, z, the
distance travelled, the yaw) fused with the mocap while it is there, alone after it, and the
mocap blended back in when it returns."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from uav_corridor.common.corridor import CorridorGeometry
from uav_corridor.common.measurements import CorridorOdometryMeasurement, PoseMeasurement
from uav_corridor.estimation.config import EstimatorConfig, VisionFusionConfig
from uav_corridor.estimation.estimator import VelocityEstimator
from uav_corridor.estimation.types import EstimatorConfigError, Event

CORRIDOR = CorridorGeometry()
LATENCY_S = 0.1  # images arrive this long after they were taken


def config(**vision: object) -> EstimatorConfig:
    v = dataclasses.replace(VisionFusionConfig(), enabled=True, input="odometry", **vision)
    return dataclasses.replace(EstimatorConfig(), vision=v, gate_sigma=5.0, max_gap_s=1.5)


def truth(t: float) -> tuple[np.ndarray, float]:
    """Corridor-frame position and yaw: along the corridor at 0.4 m/s from x = -1 m,
    weaving laterally and vertically."""
    x = -1.0 + 0.4 * t
    return np.array([x, 0.3 * math.sin(0.5 * t), 0.1 * math.sin(0.3 * t)]), \
        0.05 * math.sin(0.2 * t)


def events(t_end: float, mocap_until: float, mocap_from: float, seed: int = 0,
           outlier_at: float = -1.0, restart_at: float = -1.0, drift_m_per_m: float = 0.005
           ) -> list[tuple[float, str, object]]:
    """(arrival time, kind, measurement): 100 Hz poses outside (mocap_until, mocap_from),
    10 Hz vision stamped at capture and arriving LATENCY_S later."""
    rng = np.random.default_rng(seed)
    out: list[tuple[float, str, object]] = []
    for k in range(int(t_end * 100)):
        t = k / 100
        if t <= mocap_until or t >= mocap_from:
            p, yaw = truth(t)
            q = Rotation.from_euler("z", yaw).as_quat()
            out.append((t + 0.004, "pose", PoseMeasurement(
                t, CORRIDOR.to_world(p) + rng.normal(0, 0.001, 3), q)))
    offset, var = 3.0, 1e4  # the odometry starts from an arbitrary distance
    last_x = None
    for k in range(int(t_end * 10)):
        t = k / 10 + 0.013
        p, yaw = truth(t)
        if last_x is not None:
            step = p[0] - last_x
            offset += rng.normal(0.0, drift_m_per_m * abs(step) ** 0.5 * 0.1) + \
                drift_m_per_m * step
            var += (drift_m_per_m * abs(step)) ** 2 + 1e-6
        if restart_at > 0 and abs(t - restart_at) < 0.05:
            offset, var = offset + 7.0, var + 1e4  # lost its tracks: a new chain
        last_x = p[0]
        y, z = p[1] + rng.normal(0, 0.01), p[2] + rng.normal(0, 0.012)
        if outlier_at > 0 and abs(t - outlier_at) < 0.05:
            y += 0.5
        q = Rotation.from_euler("z", yaw + rng.normal(0, 0.003)).as_quat()
        m = CorridorOdometryMeasurement(t, p[0] + offset + rng.normal(0, 0.003), var, y, z,
                                        (0.015, 0.019), q, 0.006)
        out.append((t + LATENCY_S, "vision", m))
    return sorted(out, key=lambda e: e[0])


def fly(est: VelocityEstimator, evs: list) -> list[tuple[float, str, object, object]]:
    """Feed the events; after each, the estimate predicted to its arrival time."""
    out = []
    for arrival, kind, m in evs:
        step = est.add_pose(m, arrival) if kind == "pose" else est.add_vision_odometry(m, arrival)
        predicted = est.predicted(arrival) or est.estimate()
        out.append((arrival, est.mode(arrival), step, predicted))
    return out


def errors(run: list, t0: float, t1: float) -> np.ndarray:
    rows = []
    for arrival, _mode, _step, e in run:
        if t0 <= arrival < t1:
            p, yaw = truth(e.stamp_s)
            c = CORRIDOR.to_corridor(e.position_m)
            est_yaw = Rotation.from_quat(e.orientation_xyzw).as_euler("ZYX")[0]
            rows.append((*(c - p), est_yaw - yaw))
    return np.array(rows)


def test_the_camera_alone_holds_lateral_vertical_and_yaw_and_tracks_x() -> None:
    est = VelocityEstimator(config())
    run = fly(est, events(40.0, 8.0, 1e9))
    modes = {mode for a, mode, _, _ in run if a > 8.2}
    assert modes == {"vision"}
    err = errors(run, 8.5, 40.0)
    rms = np.sqrt(np.mean(err ** 2, axis=0))
    assert rms[1] < 0.02 and rms[2] < 0.02, rms  # lateral, vertical (1-1.2 cm noise)
    assert math.degrees(rms[3]) < 0.3, rms
    # along: only displacements are seen; the drift stays near the odometry's 0.5 %
    assert abs(err[-1, 0]) < 0.01 * (0.4 * 32) + 0.03, err[-1]
    # the covariance says what is observed: x uncertain and growing (only displacements),
    # y and z held by the vision
    axes = CORRIDOR.world_from_corridor()
    after = [next(e for a, _, _, e in run if a >= t) for t in (7.0, 12.0, 40.0)]
    var = [[float(ax @ e.position_cov @ ax) for ax in axes.T] for e in after]
    assert var[1][0] > 100 * var[0][0] and var[2][0] > 1.5 * var[1][0]
    assert var[2][1] < 0.04 ** 2 and var[2][2] < 0.04 ** 2


def test_an_outlier_is_rejected_and_counted_not_fused() -> None:
    est = VelocityEstimator(config())
    run = fly(est, events(20.0, 5.0, 1e9, outlier_at=12.0))
    rejected = [(a, s) for a, _, s, _ in run
                if Event.VISION_POSITION_REJECTED in (s.event, *s.also)]
    assert len(rejected) == 1 and abs(rejected[0][0] - 12.0 - LATENCY_S) < 0.06
    err = errors(run, 11.5, 13.0)
    assert np.max(np.abs(err[:, 1])) < 0.04  # never yanked towards the 0.5 m outlier


def test_an_odometry_restart_does_not_move_the_estimate() -> None:
    est = VelocityEstimator(config())
    run = fly(est, events(20.0, 5.0, 1e9, restart_at=12.0))
    restarted = [s for _, _, s, _ in run if Event.VISION_ODOMETRY_RESTARTED in (s.event, *s.also)]
    assert len(restarted) == 2  # the first message, and the new chain
    err = errors(run, 11.0, 14.0)
    assert np.max(np.abs(np.diff(err[:, 0]))) < 0.02  # its 7 m jump is not taken


def test_the_mocap_comes_back_blended_not_snapped() -> None:
    """30 % drift in the odometry makes a visible error by re-acquisition; the returning
    poses take it out over the blend, never in one step, and the estimate ends on them."""
    est = VelocityEstimator(config())
    run = fly(est, events(40.0, 5.0, 25.0, drift_m_per_m=0.3))
    reacquired = [a for a, _, s, _ in run if Event.REACQUIRED in s.also]
    assert len(reacquired) == 1 and 25.0 <= reacquired[0] < 25.1
    err = errors(run, 24.0, 40.0)
    before = errors(run, 24.8, 25.0)[-1, 0]
    assert abs(before) > 0.1  # there was something to correct
    assert np.max(np.abs(np.diff(err[:, 0]))) < 0.3 * abs(before)  # no step
    assert np.max(np.abs(errors(run, 32.0, 40.0)[:, 0])) < 0.01  # on the mocap again


def test_vision_odometry_needs_its_configuration() -> None:
    est = VelocityEstimator(dataclasses.replace(EstimatorConfig()))
    m = CorridorOdometryMeasurement(0.0, 0.0, 1.0, 0.0, 0.0, (0.01, 0.01),
                                    np.array([0.0, 0.0, 0.0, 1.0]), 0.01)
    with pytest.raises(EstimatorConfigError, match=r"vision\.input odometry"):
        est.add_vision_odometry(m)
    est = VelocityEstimator(config())
    assert est.add_vision_odometry(m).event is Event.VISION_STALE  # nothing before a pose
