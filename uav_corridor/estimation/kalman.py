"""Linear Kalman filter on filterpy for the position, velocity (and acceleration) of the body.

State (world frame, ordered by derivative): x = [p (3), v (3)] for the constant-velocity
model ("cv") or [p, v, a] for the constant-acceleration model ("ca"). With the known input
u (the acceleration the command implies, `known_input.py`) the prediction over dt is

    p+ = p + v dt + (u + a) dt^2/2,   v+ = v + (u + a) dt,   a+ = a     (ca)
    p+ = p + v dt + u dt^2/2,         v+ = v + u dt                      (cv)

so in "ca" the acceleration state becomes the disturbance the command does not explain
(drag, a thrust-scale error); without the input it is the whole acceleration. The process
noise is continuous white noise on the highest derivative (acceleration for cv, jerk for
ca), discretised for the true dt (filterpy `Q_continuous_white_noise`), with a smaller
density while the input is used (weighted by the share of the interval it was used).
Mocap measures p with isotropic noise; the vision corridor offsets measure two linear
combinations of p (`update_linear`); any other linear measurement of the state goes through
`update_h` (with `mahalanobis2` for its gate). `extra_states` appends states that stay
constant between measurements (random walks: the visual odometry's offset along the
corridor), after the motion model's. With the input, the interval is propagated in one
step with the exact piecewise-constant input response (`models.input_response`).
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from filterpy.common import Q_continuous_white_noise
from filterpy.kalman import KalmanFilter

from uav_corridor.estimation.models import (
    Segment,
    input_fraction,
    input_response,
    integrator_chain,
)
from uav_corridor.util.config import param

_I3 = np.eye(3)


@dataclass(frozen=True)
class KalmanConfig:
    model: str = param("ca", "motion model: cv (constant velocity) or ca (constant "
                             "acceleration)", choices=("cv", "ca"))
    position_noise_m: float = param(0.001, "mocap position noise, 1 sigma per axis",
                                    min=1e-6, max=1.0, unit="m")
    accel_noise_m_s2_rthz: float = param(
        0.5, "cv without input: white acceleration noise density",
        min=1e-6, max=1e3, unit="m/s^2/sqrt(Hz)")
    jerk_noise_m_s3_rthz: float = param(
        1.5, "ca without input: white jerk noise density",
        min=1e-6, max=1e4, unit="m/s^3/sqrt(Hz)")
    input_accel_noise_m_s2_rthz: float = param(
        0.1, "cv with the command input: density of the input's acceleration error",
        min=1e-6, max=1e3, unit="m/s^2/sqrt(Hz)")
    input_jerk_noise_m_s3_rthz: float = param(
        0.3, "ca with the command input: jerk density of the unexplained acceleration",
        min=1e-6, max=1e4, unit="m/s^3/sqrt(Hz)")
    initial_velocity_std_m_s: float = param(1.0, "velocity uncertainty at initialisation",
                                            min=1e-6, max=100.0, unit="m/s")
    initial_acceleration_std_m_s2: float = param(
        3.0, "acceleration uncertainty at initialisation (ca)", min=1e-6, max=1000.0,
        unit="m/s^2")

    @property
    def order(self) -> int:
        """Number of derivatives in the state per axis (2 for cv, 3 for ca)."""
        return 2 if self.model == "cv" else 3


def _per_axis_to_3d(block: np.ndarray) -> np.ndarray:
    """A per-axis (n, n) matrix for three axes, ordered by derivative ([x y z x' y' z'])
    (np.kron(block, I3) by broadcasting: kron itself costs more than the whole update)."""
    n = block.shape[0]
    return (block[:, None, :, None] * _I3[None, :, None, :]).reshape(3 * n, 3 * n)


@functools.lru_cache(maxsize=8192)
def _transition(order: int, dt_us: int, extra: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """F and Q (for unit noise density) of the 3-axis model over dt_us microseconds (and
    `extra` constant states), cached: the stream's dt takes a few thousand distinct values,
    and filterpy's Q costs more than the rest of an update."""
    dt_s = dt_us * 1e-6
    phi, _ = integrator_chain(order, dt_s)
    n = 3 * order
    f, q = np.eye(n + extra), np.zeros((n + extra, n + extra))
    f[:n, :n] = _per_axis_to_3d(phi)
    q[:n, :n] = _per_axis_to_3d(Q_continuous_white_noise(order, dt_s, 1.0))
    f.setflags(write=False)
    q.setflags(write=False)
    return f, q


class KalmanBackend:
    """The filter itself; `estimation.estimator.VelocityEstimator` does the bookkeeping."""

    #: variance of an extra state before anything measured it
    UNKNOWN_VARIANCE = 1e6

    def __init__(self, config: KalmanConfig, extra_states: int = 0) -> None:
        self.config = config
        self.order = config.order
        self.extra = extra_states
        self.dim = 3 * self.order + extra_states
        self.kf = KalmanFilter(dim_x=self.dim, dim_z=3)
        self.kf.H = np.hstack([_I3, np.zeros((3, self.dim - 3))])
        self.kf.R = _I3 * config.position_noise_m ** 2
        self._identity = np.eye(self.dim)
        self._noise_density = {
            False: (config.accel_noise_m_s2_rthz if self.order == 2
                    else config.jerk_noise_m_s3_rthz) ** 2,
            True: (config.input_accel_noise_m_s2_rthz if self.order == 2
                   else config.input_jerk_noise_m_s3_rthz) ** 2,
        }

    def initialise(self, position_m: np.ndarray,
                   position_var_m2: np.ndarray | None = None) -> None:
        """State at `position_m`, velocity 0, extra states unknown; the position's variance
        is the mocap's unless given (3,)."""
        x = np.zeros((self.dim, 1))
        x[:3, 0] = position_m
        self.kf.x = x
        variances = [self.config.position_noise_m ** 2, self.config.initial_velocity_std_m_s ** 2,
                     self.config.initial_acceleration_std_m_s2 ** 2][:self.order]
        diag = np.concatenate([np.repeat(variances, 3), np.full(self.extra,
                                                                self.UNKNOWN_VARIANCE)])
        if position_var_m2 is not None:
            diag[:3] = position_var_m2
        self.kf.P = np.diag(diag)

    def predict(self, dt_s: float, segments: Sequence[Segment]) -> None:
        """Propagate by dt_s; `segments` split it where the known input changes."""
        f, q_unit = _transition(self.order, max(1, round(dt_s * 1e6)), self.extra)
        share = input_fraction(segments)
        density = share * self._noise_density[True] + (1 - share) * self._noise_density[False]
        response = input_response(self.order, segments)
        if response is None:
            self.kf.predict(F=f, Q=q_unit * density)
        else:
            u = np.zeros((self.dim, 1))
            u[:3 * self.order, 0] = response.reshape(-1)
            self.kf.predict(u=u, B=self._identity, F=f, Q=q_unit * density)

    def predicted_position(self) -> np.ndarray:
        return self.kf.x[:3, 0].copy()

    def update_position(self, position_m: np.ndarray) -> None:
        self.kf.update(np.reshape(position_m, (3, 1)))

    def update_linear(self, rows: np.ndarray, values: np.ndarray, std: np.ndarray) -> None:
        """Measurement z = rows @ p (rows (k, 3) in the world frame) with per-row 1-sigma std."""
        h = np.hstack([rows, np.zeros((rows.shape[0], self.dim - 3))])
        self.kf.update(np.reshape(values, (-1, 1)), R=np.diag(np.square(std)), H=h)

    def linear_innovation(self, rows: np.ndarray, values: np.ndarray) -> np.ndarray:
        return np.asarray(values, float) - rows @ self.kf.x[:3, 0]

    # --- general linear measurements of the whole state -------------------------------------

    def innovation_h(self, h: np.ndarray, values: np.ndarray) -> np.ndarray:
        return np.asarray(values, float).reshape(-1) - (h @ self.kf.x).reshape(-1)

    def mahalanobis2(self, h: np.ndarray, values: np.ndarray, r: np.ndarray) -> float:
        """Squared Mahalanobis distance of measurement z = h x + noise(r) from the state."""
        nu = self.innovation_h(h, values)
        s = h @ self.kf.P @ h.T + r
        return float(nu @ np.linalg.solve(s, nu))

    def update_h(self, h: np.ndarray, values: np.ndarray, r: np.ndarray) -> None:
        self.kf.update(np.reshape(values, (-1, 1)), R=r, H=h)

    def set_state(self, index: int, value: float, variance: float) -> None:
        """Set one state, uncorrelated with the others (an extra state restarting)."""
        self.kf.x[index, 0] = value
        self.kf.P[index, :] = 0.0
        self.kf.P[:, index] = 0.0
        self.kf.P[index, index] = variance

    def add_variance(self, index: int, variance: float) -> None:
        """Process noise on one state (an extra state's random walk)."""
        self.kf.P[index, index] += variance

    def state(self, index: int) -> float:
        return float(self.kf.x[index, 0])

    def variance(self, index: int) -> float:
        return float(self.kf.P[index, index])

    def position(self) -> np.ndarray:
        return self.kf.x[:3, 0].copy()

    def velocity(self) -> np.ndarray:
        return self.kf.x[3:6, 0].copy()

    def acceleration_state(self) -> np.ndarray | None:
        return self.kf.x[6:9, 0].copy() if self.order == 3 else None

    def position_cov(self) -> np.ndarray:
        return self.kf.P[:3, :3].copy()

    def velocity_cov(self) -> np.ndarray:
        return self.kf.P[3:6, 3:6].copy()
