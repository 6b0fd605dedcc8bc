"""The heading (yaw) filter: the commanded yaw rate as the known input, mocap and vision yaw
as measurements.

One-state Kalman filter (filterpy) on the yaw psi of base_link in the world (ENU, about z):

    psi+ = psi + r dt,   Q = q^2 dt,

with r the commanded yaw rate held over each command's segment (`known_input.CommandHistory`
segments; no command: r = 0, and the larger `no_input_noise`). Measurements: the mocap
yaw (`mocap_noise_rad`) and the vision's (`vision.odometry`: the vanishing-point rotation
through the camera mount and the corridor's heading), each an angle: innovations are
wrapped to (-pi, pi]. A measurement taken `lag_s` before the filter's time is compared
with psi - r lag_s. The variance is what the odometry's yaw covariance reports.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from filterpy.kalman import KalmanFilter

from uav_corridor.util.config import param


@dataclass(frozen=True)
class HeadingConfig:
    mocap_noise_rad: float = param(0.003, "mocap yaw noise, 1 sigma", min=1e-6, max=1.0,
                                   unit="rad")
    input_noise_rad_s_rthz: float = param(
        0.01, "yaw-rate error density while the commanded yaw rate is the input", min=1e-6,
        max=10.0, unit="rad/s/sqrt(Hz)")
    no_input_noise_rad_s_rthz: float = param(
        0.3, "yaw-rate density without a usable command", min=1e-6, max=10.0,
        unit="rad/s/sqrt(Hz)")
    initial_std_rad: float = param(0.5, "yaw uncertainty before any yaw measurement",
                                   min=1e-6, max=10.0, unit="rad")


def wrap(angle_rad: float) -> float:
    """Angle to (-pi, pi]."""
    return math.atan2(math.sin(angle_rad), math.cos(angle_rad))


class HeadingFilter:
    def __init__(self, config: HeadingConfig) -> None:
        self.config = config
        self.kf = KalmanFilter(dim_x=1, dim_z=1)
        self.kf.H = np.array([[1.0]])
        self.initialised = False
        self.initialise(0.0, config.initial_std_rad)
        self.initialised = False

    def initialise(self, yaw_rad: float, std_rad: float) -> None:
        self.kf.x = np.array([[wrap(yaw_rad)]])
        self.kf.P = np.array([[std_rad ** 2]])
        self.initialised = True

    @property
    def yaw_rad(self) -> float:
        return float(self.kf.x[0, 0])

    @property
    def variance(self) -> float:
        return float(self.kf.P[0, 0])

    def predict(self, segments: list[tuple[float, float | None]]) -> None:
        """Propagate over segments (duration_s, commanded yaw rate or None)."""
        c = self.config
        turn = sum(d * r for d, r in segments if r is not None)
        var = sum(d * (c.no_input_noise_rad_s_rthz if r is None else
                       c.input_noise_rad_s_rthz) ** 2 for d, r in segments)
        self.kf.x = np.array([[wrap(self.yaw_rad + turn)]])
        self.kf.P = self.kf.P + var

    def innovation(self, yaw_rad: float, lag_s: float = 0.0, rate_rad_s: float = 0.0
                   ) -> float:
        return wrap(yaw_rad - (self.yaw_rad - lag_s * rate_rad_s))

    def mahalanobis2(self, yaw_rad: float, std_rad: float, lag_s: float = 0.0,
                     rate_rad_s: float = 0.0) -> float:
        nu = self.innovation(yaw_rad, lag_s, rate_rad_s)
        return nu * nu / (self.variance + std_rad ** 2)

    def update(self, yaw_rad: float, std_rad: float, lag_s: float = 0.0,
               rate_rad_s: float = 0.0) -> None:
        """Fuse a yaw measured `lag_s` before the filter's time (the vehicle turning at
        `rate_rad_s` meanwhile); the first one initialises."""
        if not self.initialised:
            self.initialise(yaw_rad + lag_s * rate_rad_s, std_rad)
            return
        nu = self.innovation(yaw_rad, lag_s, rate_rad_s)
        # the innovation is wrapped: update on it directly (filterpy would subtract angles)
        self.kf.update(np.array([[self.yaw_rad + nu]]), R=np.array([[std_rad ** 2]]))
        self.kf.x = np.array([[wrap(self.yaw_rad)]])
