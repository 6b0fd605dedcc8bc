"""The filterpy Kalman filter: its matrices for the true dt, the exact input response, and
what the filter does with exact and noisy data."""

from __future__ import annotations

import numpy as np
import pytest
from filterpy.common import Q_continuous_white_noise
from scipy.linalg import solve_discrete_are

from uav_corridor.estimation.kalman import KalmanBackend, KalmanConfig, _per_axis_to_3d
from uav_corridor.estimation.models import input_fraction, input_response, integrator_chain


@pytest.mark.parametrize("order", [2, 3])
def test_per_axis_expansion_is_kron_with_identity(order: int) -> None:
    block = np.arange(order * order, dtype=float).reshape(order, order)
    np.testing.assert_array_equal(_per_axis_to_3d(block), np.kron(block, np.eye(3)))
    q = Q_continuous_white_noise(order, 0.01, 2.0)
    expected = Q_continuous_white_noise(order, 0.01, 2.0, block_size=3, order_by_dim=False)
    np.testing.assert_allclose(_per_axis_to_3d(q), expected)


@pytest.mark.parametrize("order", [2, 3])
def test_input_response_is_exact_for_piecewise_constant_input(order: int) -> None:
    segments = [(0.003, np.array([1.0, -2.0, 0.5])), (0.002, None),
                (0.005, np.array([-3.0, 0.0, 4.0]))]
    response = input_response(order, segments)
    # integrate p'' = u with tiny Euler steps
    p, v, dt = np.zeros(3), np.zeros(3), 1e-6
    for duration, u in segments:
        for _ in range(round(duration / dt)):
            a = np.zeros(3) if u is None else u
            p, v = p + v * dt + 0.5 * a * dt ** 2, v + a * dt
    np.testing.assert_allclose(response[0], p, rtol=1e-4, atol=1e-12)
    np.testing.assert_allclose(response[1], v, rtol=1e-6)
    if order == 3:
        np.testing.assert_array_equal(response[2], 0.0)  # the input never enters the a state
    assert input_response(order, [(0.01, None)]) is None
    assert input_fraction(segments) == pytest.approx(0.8)


@pytest.mark.parametrize("model", ["cv", "ca"])
def test_exact_constant_velocity_is_tracked_with_shrinking_covariance(model: str) -> None:
    kf = KalmanBackend(KalmanConfig(model=model))
    velocity = np.array([1.0, -2.0, 0.3])
    kf.initialise(np.zeros(3))
    p0 = kf.velocity_cov()[0, 0]
    t = 0.0
    for dt in np.random.default_rng(0).uniform(0.008, 0.012, 300):
        t += dt
        kf.predict(dt, [(dt, None)])
        kf.update_position(velocity * t)
    np.testing.assert_allclose(kf.velocity(), velocity, atol=1e-3)
    assert kf.velocity_cov()[0, 0] < 1e-2 * p0


@pytest.mark.parametrize("model", ["cv", "ca"])
def test_covariance_converges_to_the_riccati_steady_state(model: str) -> None:
    config = KalmanConfig(model=model)
    kf = KalmanBackend(config)
    kf.initialise(np.zeros(3))
    for _ in range(2000):
        kf.predict(0.01, [(0.01, None)])
        kf.update_position(np.zeros(3))
    order = config.order
    phi, _ = integrator_chain(order, 0.01)
    density = (config.accel_noise_m_s2_rthz if order == 2 else config.jerk_noise_m_s3_rthz)
    q = Q_continuous_white_noise(order, 0.01, density ** 2)
    h = np.eye(order)[:1]
    r = np.array([[config.position_noise_m ** 2]])
    prior = solve_discrete_are(phi.T, h.T, q, r)
    posterior = prior - prior @ h.T @ np.linalg.inv(h @ prior @ h.T + r) @ h @ prior
    np.testing.assert_allclose(kf.kf.P[::3, ::3], posterior, rtol=1e-6)


def test_prediction_matches_the_model_for_the_true_dt() -> None:
    kf = KalmanBackend(KalmanConfig(model="ca"))
    kf.initialise(np.array([1.0, 2.0, 3.0]))
    kf.kf.x[3:6, 0] = [1.0, 0.0, -1.0]
    kf.kf.x[6:9, 0] = [0.0, 2.0, 0.0]
    u = np.array([0.5, 0.0, 0.0])
    kf.predict(0.1, [(0.1, u)])
    phi, gamma = integrator_chain(3, 0.1)
    expected_x = phi @ np.array([[1.0, 2.0, 3.0], [1.0, 0.0, -1.0], [0.0, 2.0, 0.0]])
    expected_x += np.outer(gamma, u)
    np.testing.assert_allclose(kf.position(), expected_x[0])
    np.testing.assert_allclose(kf.velocity(), expected_x[1])


def test_linear_measurement_corrects_only_the_measured_directions() -> None:
    kf = KalmanBackend(KalmanConfig(model="cv"))
    kf.initialise(np.zeros(3))
    kf.kf.P[:3, :3] = np.eye(3)  # 1 m uncertain everywhere
    rows = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])  # y and z
    kf.update_linear(rows, np.array([0.5, -0.2]), np.array([0.01, 0.01]))
    assert kf.position()[0] == 0.0
    np.testing.assert_allclose(kf.position()[1:], [0.5, -0.2], atol=1e-3)
    assert kf.position_cov()[0, 0] == 1.0
    assert kf.position_cov()[1, 1] < 1e-3
