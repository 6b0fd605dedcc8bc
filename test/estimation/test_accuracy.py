"""Velocity accuracy on the issue's reference trajectories and on the real EuRoC flight.

Done-when figures (issue 6): corridor-flight-like sinusoids at 100 Hz with 1 mm noise ->
Kalman 3D velocity RMS <= 0.03 m/s without the command, <= 0.015 m/s with it, finite
differences about 0.24; EuRoC ground-truth positions at 100 Hz + 1 mm noise -> Kalman
<= 0.05 m/s against the recorded velocity.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import numpy as np
import pytest

from uav_corridor.common.measurements import PoseMeasurement
from uav_corridor.estimation import euroc
from uav_corridor.estimation import trajectories as tr
from uav_corridor.estimation.estimator import BodyOffsetConfig, EstimatorConfig
from uav_corridor.estimation.evaluate import run_estimator, velocity_rms
from uav_corridor.estimation.finite_difference import finite_difference_velocity
from uav_corridor.estimation.kalman import KalmanConfig
from uav_corridor.estimation.known_input import KnownInputConfig
from uav_corridor.util.paths import DataNotFoundError

A_MAX = 19.6
DURATION_S = 20.0


@dataclass(frozen=True)
class Scenario:
    poses: list[PoseMeasurement]
    truth: tr.Truth  # dense, for interpolation


@cache
def scenario(axes: tuple[tr.Sinusoid, ...] = tr.CORRIDOR_AXES) -> Scenario:
    rng = np.random.default_rng(5)
    truth = tr.sinusoid_truth(tr.sample_times(DURATION_S, rng=rng), axes)
    dense = tr.sinusoid_truth(np.arange(0.0, DURATION_S + 0.1, 0.001), axes)
    return Scenario(tr.measurements(truth, noise_m=0.001, rng=rng), dense)


def score(config: EstimatorConfig, s: Scenario, commands: list | tuple = ()) -> float:
    run = run_estimator(config, s.poses, commands)
    return velocity_rms(run.t_s, run.velocity_m_s, s.truth.t_s, s.truth.velocity_m_s)


def config(method: str = "kalman", model: str = "ca") -> EstimatorConfig:
    return EstimatorConfig(method=method, kalman=KalmanConfig(model=model),
                           command=KnownInputConfig(max_thrust_accel_m_s2=A_MAX))


def test_reference_trajectory_is_what_the_issue_asks_for() -> None:
    s = scenario()
    peak = np.abs(s.truth.acceleration_m_s2).max(axis=0)
    assert peak.max() == pytest.approx(2.5, abs=0.01)
    t = np.array([p.stamp_s for p in s.poses])
    assert np.median(np.diff(t)) == pytest.approx(0.01, abs=2e-4)
    t_fd, v_fd = finite_difference_velocity(t, np.array([p.position_m for p in s.poses]))
    fd = velocity_rms(t_fd, v_fd, s.truth.t_s, s.truth.velocity_m_s)
    assert 0.22 <= fd <= 0.27  # the issue's "about 0.24"


def test_kalman_without_command_input() -> None:
    assert score(config(), scenario()) <= 0.03


@pytest.mark.parametrize("errors", [
    {}, {"thrust_scale": 1.03}, {"lag_s": 0.03},
    {"attitude_noise_rad": 0.017, "thrust_noise": 0.02}],
    ids=["nominal", "max-thrust-3%-off", "vehicle-30ms-late", "1deg-2%-command-noise"])
def test_kalman_with_command_input(errors: dict) -> None:
    commands = tr.synthetic_commands(DURATION_S, A_MAX, rng=np.random.default_rng(7), **errors)
    with_input = score(config(), scenario(), commands)
    assert with_input <= 0.015
    assert with_input < 0.6 * score(config(), scenario())


def test_stress_trajectory_every_axis_at_2_5_m_s2() -> None:
    assert score(config(), scenario(tr.AGGRESSIVE_AXES)) <= 0.035


@pytest.mark.parametrize(("method", "model", "use_input", "bound"), [
    ("kalman", "cv", False, 0.08), ("kalman", "cv", True, 0.025),
    ("observer", "", False, 0.035), ("observer", "", True, 0.025)])
def test_other_estimators_stay_well_below_finite_differences(
        method: str, model: str, use_input: bool, bound: float) -> None:
    commands = (tr.synthetic_commands(DURATION_S, A_MAX, rng=np.random.default_rng(7))
                if use_input else ())
    assert score(config(method, model or "ca"), scenario(), commands) <= bound


@cache
def euroc_data() -> tuple[euroc.GroundTruth, euroc.PoseSeries, np.ndarray]:
    try:
        folder = euroc.sequence_dir()
    except DataNotFoundError as exc:
        pytest.skip(str(exc))
    truth = euroc.load_groundtruth(folder / "state_groundtruth_estimate0" / "data.csv")
    vicon = euroc.load_vicon(folder / "vicon0" / "data.csv")
    return truth, vicon, euroc.load_t_bs(folder / "vicon0" / "sensor.yaml")


@pytest.mark.realdata
@pytest.mark.parametrize(("method", "bound"), [("kalman", 0.05), ("observer", 0.065)])
def test_euroc_ground_truth_positions_at_100hz_with_1mm_noise(method: str, bound: float
                                                              ) -> None:
    truth, _, _ = euroc_data()
    sampled = truth.every(2)
    noisy = sampled.position_m + np.random.default_rng(3).normal(0.0, 0.001,
                                                                 sampled.position_m.shape)
    poses = euroc.PoseSeries(sampled.t_ns, noisy, sampled.orientation_xyzw).measurements()
    run = run_estimator(config(method), poses)
    rms = velocity_rms(run.t_s, run.velocity_m_s, truth.t_s, truth.velocity_m_s)
    assert rms <= bound
    t_fd, v_fd = finite_difference_velocity(sampled.t_s, noisy)
    assert velocity_rms(t_fd, v_fd, truth.t_s, truth.velocity_m_s) > 4 * rms


@pytest.mark.realdata
def test_euroc_raw_vicon_poses_moved_to_the_body_agree_with_the_ground_truth() -> None:
    """The real Vicon stream (marker body, its own clock, real noise and jitter), moved to
    the IMU body by T_BS: the estimate is compared with the ground-truth velocity."""
    truth, vicon, t_bs = euroc_data()
    translation, rotation = euroc.body_in_marker(t_bs)
    body = euroc.to_body(vicon, translation, rotation)
    offset = euroc.align_clock_offset_s(body, truth)
    poses = [PoseMeasurement(m.stamp_s - offset, m.position_m, m.orientation_xyzw)
             for m in vicon.measurements()]
    cfg = EstimatorConfig(body=BodyOffsetConfig(tuple(translation), tuple(rotation)))
    run = run_estimator(cfg, poses)
    inside = (run.t_s > truth.t_s[0] + 1.0) & (run.t_s < truth.t_s[-1])
    rms = velocity_rms(run.t_s[inside], run.velocity_m_s[inside], truth.t_s, truth.velocity_m_s,
                       skip_s=0.0)
    assert rms <= 0.045
    without_body = run_estimator(EstimatorConfig(), poses)
    inside = (without_body.t_s > truth.t_s[0] + 1.0) & (without_body.t_s < truth.t_s[-1])
    assert velocity_rms(without_body.t_s[inside], without_body.velocity_m_s[inside],
                        truth.t_s, truth.velocity_m_s, skip_s=0.0) > 2 * rms
