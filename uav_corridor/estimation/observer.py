"""Luenberger (high-gain) observer per axis on the double-integrator model, by pole placement.

Per axis the model is a chain of integrators, x = [p, v] (order 2) or [p, v, d] (order 3,
d = the acceleration the input does not explain, or the whole acceleration without input):

    x+ = Phi(dt) x + Gamma(dt) u,    y = C x = p,

and the observer is the predictor-corrector ("current") form

    x^- = Phi x + Gamma u,    x = x^- + L(dt) (y - C x^-),

whose error obeys e+ = (I - L C) Phi e. The poles are the parameters: continuous-time
poles s_i (rad/s, negative reals, repeated allowed) are mapped to z_i = exp(s_i dt) for the
true dt of each step, and L(dt) places eig((I - L C) Phi) at the z_i, so the error decays
as designed whatever the sampling jitter. Placing all poles at -omega/eps is the classic
high-gain observer. The designed settling time (`design_settling_time_s`) is the 2 % time
of the velocity error after an initial velocity error, from the continuous-time design.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from uav_corridor.estimation.models import Segment, input_response, integrator_chain
from uav_corridor.estimation.types import EstimatorConfigError
from uav_corridor.util.config import param


@dataclass(frozen=True)
class ObserverConfig:
    poles_rad_s: tuple[float, ...] = param(
        (-20.0, -20.0, -20.0), "continuous-time observer poles per axis; 2 poles: [p, v], "
                            "3 poles: [p, v, acceleration]", unit="rad/s")
    position_noise_m: float = param(0.001, "mocap position noise, 1 sigma (for the reported "
                                           "covariance)", min=1e-6, max=1.0, unit="m")
    initial_velocity_std_m_s: float = param(1.0, "velocity uncertainty at initialisation "
                                                 "(for the reported covariance)",
                                            min=1e-6, max=100.0, unit="m/s")

    def __post_init__(self) -> None:
        check_poles(self.poles_rad_s)

    @property
    def order(self) -> int:
        return len(self.poles_rad_s)


def check_poles(poles: tuple[float, ...]) -> None:
    if len(poles) not in (2, 3):
        raise EstimatorConfigError(f"the observer needs 2 or 3 poles, got {len(poles)}")
    if not all(math.isfinite(p) and p < 0 for p in poles):
        raise EstimatorConfigError(f"observer poles must be finite and negative: {poles}")


def ackermann_gain(a: np.ndarray, b: np.ndarray, poles: np.ndarray) -> np.ndarray:
    """Row gain k with eig(a - b k) = poles for a single-input pair (a, b).

    Ackermann's formula, written here because scipy.signal.place_poles cannot place a pole
    more often than rank(b) = 1 times, and the critically damped (repeated-pole) design is
    the natural one for an observer.
    """
    n = a.shape[0]
    ctrb = np.column_stack([np.linalg.matrix_power(a, i) @ b for i in range(n)])
    coeffs = np.real(np.poly(poles))  # characteristic polynomial, highest power first
    phi_a = sum(c * np.linalg.matrix_power(a, n - i) for i, c in enumerate(coeffs))
    e_n = np.zeros(n)
    e_n[-1] = 1.0
    return np.linalg.solve(ctrb.T, e_n) @ phi_a


@functools.lru_cache(maxsize=4096)
def discrete_gain(poles_rad_s: tuple[float, ...], dt_us: int) -> np.ndarray:
    """L (order,) of the current observer for a step of dt_us microseconds."""
    dt_s = dt_us * 1e-6
    phi, _ = integrator_chain(len(poles_rad_s), dt_s)
    c = np.zeros(len(poles_rad_s))
    c[0] = 1.0
    z = np.exp(np.asarray(poles_rad_s) * dt_s)
    # eig((I - L C) Phi) = eig(Phi^T - (C Phi)^T L^T): place the dual pair's poles.
    gain = ackermann_gain(phi.T, (c @ phi).reshape(-1, 1), z)
    gain.setflags(write=False)
    return gain


def continuous_gain(poles_rad_s: tuple[float, ...]) -> np.ndarray:
    """L (order,) with eig(A - L C) = poles for the continuous-time integrator chain."""
    n = len(poles_rad_s)
    a = np.diag(np.ones(n - 1), 1)
    c = np.zeros((1, n))
    c[0, 0] = 1.0
    return ackermann_gain(a.T, c.T, np.asarray(poles_rad_s, float))


def design_settling_time_s(poles_rad_s: tuple[float, ...], tolerance: float = 0.02) -> float:
    """Time after which the velocity error stays within `tolerance` of an initial velocity
    error (continuous-time design, no noise, no unmodelled acceleration)."""
    check_poles(poles_rad_s)
    n = len(poles_rad_s)
    a = np.diag(np.ones(n - 1), 1)
    a_err = a - np.outer(continuous_gain(poles_rad_s), np.eye(n)[0])
    e0 = np.eye(n)[1]
    horizon = 30.0 / min(abs(p) for p in poles_rad_s)
    times = np.linspace(0.0, horizon, 6001)
    step = expm(a_err * (times[1] - times[0]))
    errors = np.empty(times.size)
    e = e0
    for i in range(times.size):
        errors[i] = abs(e[1])
        e = step @ e
    outside = np.nonzero(errors > tolerance)[0]
    return float(times[outside[-1] + 1]) if outside.size else 0.0


class ObserverBackend:
    """Three identical per-axis observers (columns of a (order, 3) state)."""

    def __init__(self, config: ObserverConfig) -> None:
        self.config = config
        self.order = config.order
        self._poles = tuple(float(p) for p in config.poles_rad_s)
        self._x = np.zeros((self.order, 3))
        self._p = np.zeros((self.order, self.order))  # noise-induced error covariance, per axis
        self._dt_since_update_s = 0.0

    def initialise(self, position_m: np.ndarray) -> None:
        self._x = np.zeros((self.order, 3))
        self._x[0] = position_m
        variances = [self.config.position_noise_m ** 2,
                     self.config.initial_velocity_std_m_s ** 2, 10.0][:self.order]
        self._p = np.diag(variances)
        self._dt_since_update_s = 0.0

    def predict(self, dt_s: float, segments: Sequence[Segment]) -> None:
        """Propagate by dt_s; `segments` split it where the known input changes."""
        phi, _ = integrator_chain(self.order, dt_s)
        self._x = phi @ self._x
        response = input_response(self.order, segments)
        if response is not None:
            self._x += response
        self._p = phi @ self._p @ phi.T
        self._dt_since_update_s += dt_s

    def predicted_position(self) -> np.ndarray:
        return self._x[0].copy()

    def update_position(self, position_m: np.ndarray) -> None:
        dt_us = max(1, round(self._dt_since_update_s * 1e6))
        gain = discrete_gain(self._poles, dt_us)
        self._x += np.outer(gain, np.asarray(position_m) - self._x[0])
        i_lc = np.eye(self.order) - np.outer(gain, np.eye(self.order)[0])
        self._p = (i_lc @ self._p @ i_lc.T
                   + np.outer(gain, gain) * self.config.position_noise_m ** 2)
        self._dt_since_update_s = 0.0

    def position(self) -> np.ndarray:
        return self._x[0].copy()

    def velocity(self) -> np.ndarray:
        return self._x[1].copy()

    def acceleration_state(self) -> np.ndarray | None:
        return self._x[2].copy() if self.order == 3 else None

    def position_cov(self) -> np.ndarray:
        return np.eye(3) * self._p[0, 0]

    def velocity_cov(self) -> np.ndarray:
        return np.eye(3) * self._p[1, 1]
