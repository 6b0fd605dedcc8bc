"""Pole placement of the per-axis observer and its convergence within the designed time."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import place_poles

from uav_corridor.common.measurements import PoseMeasurement
from uav_corridor.estimation import trajectories as tr
from uav_corridor.estimation.estimator import EstimatorConfig
from uav_corridor.estimation.evaluate import run_estimator
from uav_corridor.estimation.known_input import KnownInputConfig
from uav_corridor.estimation.models import integrator_chain
from uav_corridor.estimation.observer import (
    ObserverConfig,
    ackermann_gain,
    continuous_gain,
    design_settling_time_s,
    discrete_gain,
)
from uav_corridor.estimation.types import EstimatorConfigError

POLES = [(-20.0, -20.0, -20.0), (-9.0, -9.0), (-5.0, -8.0, -12.0), (-20.0, -25.0)]


@pytest.mark.parametrize("poles", POLES)
@pytest.mark.parametrize("dt_s", [0.0078, 0.01, 0.0142, 0.05])
def test_discrete_gain_places_the_error_poles_at_exp_s_dt(poles: tuple[float, ...],
                                                          dt_s: float) -> None:
    n = len(poles)
    gain = discrete_gain(poles, round(dt_s * 1e6))
    phi, _ = integrator_chain(n, round(dt_s * 1e6) * 1e-6)
    error_dynamics = (np.eye(n) - np.outer(gain, np.eye(n)[0])) @ phi
    np.testing.assert_allclose(np.poly(np.linalg.eigvals(error_dynamics)).real,
                               np.poly(np.exp(np.array(poles) * dt_s)), atol=1e-7)


@pytest.mark.parametrize("poles", [(-5.0, -8.0, -12.0), (-20.0, -25.0)])
def test_ackermann_agrees_with_scipy_place_poles_for_distinct_poles(poles: tuple[float, ...]
                                                                    ) -> None:
    n = len(poles)
    a = np.diag(np.ones(n - 1), 1)
    b = np.eye(n)[:, [0]]
    ours = ackermann_gain(a.T, b, np.array(poles))
    theirs = place_poles(a.T, b, np.array(poles)).gain_matrix[0]
    np.testing.assert_allclose(ours, theirs, rtol=1e-9)
    np.testing.assert_allclose(continuous_gain(poles), ours)


def test_double_pole_gain_and_settling_time_match_the_closed_form() -> None:
    # s^2 + l1 s + l2 = (s + w)^2; the velocity error after a unit initial velocity error is
    # E_v(s) = (s + l1) / (s + w)^2, i.e. (1 + w t) e^(-w t): 2 % at w t = 5.83
    w = 10.0
    np.testing.assert_allclose(continuous_gain((-w, -w)), [2 * w, w ** 2])
    t = np.linspace(0.0, 3.0, 300001)
    error = (1 + w * t) * np.exp(-w * t)
    expected = t[np.nonzero(error > 0.02)[0][-1]]
    assert design_settling_time_s((-w, -w)) == pytest.approx(expected, abs=2e-3)


@pytest.mark.parametrize(("poles", "match"), [
    ((-1.0,), "2 or 3 poles"), ((-1.0, 2.0), "negative"), ((-1.0, float("nan")), "negative"),
    ((-1.0, -2.0, -3.0, -4.0), "2 or 3 poles")])
def test_bad_poles_are_rejected(poles: tuple[float, ...], match: str) -> None:
    with pytest.raises(EstimatorConfigError, match=match):
        ObserverConfig(poles_rad_s=poles)


def _velocity_errors(poles: tuple[float, ...], commands: bool) -> tuple[np.ndarray, np.ndarray]:
    """Noise-free run from a wrong initial velocity (the estimator starts at v = 0)."""
    rng = np.random.default_rng(11)
    t = tr.sample_times(3.0, jitter_s=0.002, rng=rng, start_s=0.5)
    if commands:
        truth = tr.sinusoid_truth(t)
        cmds = tr.synthetic_commands(3.5, 20.0, attitude_noise_rad=0.0, thrust_noise=0.0,
                                     rate_hz=1000.0, rng=rng)
    else:  # constant velocity 1.5 m/s: the model is exact without an input
        truth = tr.Truth(t, np.outer(t, [1.5, -0.5, 0.2]), np.tile([1.5, -0.5, 0.2], (t.size, 1)),
                         np.zeros((t.size, 3)), np.zeros(t.size))
        cmds = []
    poses = tr.measurements(truth, noise_m=0.0)
    config = EstimatorConfig(method="observer", observer=ObserverConfig(poles_rad_s=poles),
                             command=KnownInputConfig(max_thrust_accel_m_s2=20.0))
    run = run_estimator(config, poses, cmds)
    truth_v = truth.velocity_m_s[: run.t_s.size]
    return run.t_s - run.t_s[0], np.linalg.norm(run.velocity_m_s - truth_v, axis=1)


@pytest.mark.parametrize("poles", POLES)
@pytest.mark.parametrize("commands", [False, True])
def test_observer_converges_within_its_designed_settling_time(poles: tuple[float, ...],
                                                              commands: bool) -> None:
    t, error = _velocity_errors(poles, commands)
    settle = design_settling_time_s(poles)
    initial = error[0]
    assert initial > 0.5
    after = error[t >= settle + 0.015]  # one sample after the designed time
    assert after.max() <= 0.02 * initial + (0.003 if commands else 1e-9)
    before = error[t < 0.5 * settle]
    assert before.max() > 0.05 * initial  # not converged long before: the design is real


def test_observer_order_follows_the_number_of_poles() -> None:
    config = EstimatorConfig(method="observer", observer=ObserverConfig(poles_rad_s=(-9.0, -9.0)))
    p = PoseMeasurement(0.0, np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]))
    run = run_estimator(config, [p])
    assert run.velocity_m_s.shape == (1, 3)
    assert ObserverConfig(poles_rad_s=(-9.0, -9.0)).order == 2
