"""Rotor and motor model of the vehicle (pure): speeds with first-order lag -> body wrench.

Each motor follows its speed command with a first-order lag of time constant tau,
discretised exactly for the physics step: w += (1 - exp(-dt/tau)) (w_cmd - w). Rotor i gives
thrust f_i = k_f w_i^2 along base_link +z at (x_i, y_i) and the drag torque
Q_i = k_m w_i^2 opposite to its spin. Linear drag F_d = -diag(c) v_body acts at the CoM.
"""

from __future__ import annotations

import math

from uav_corridor.common.platform import Platform
from uav_corridor.sim.fastmath import Vec3
from uav_corridor.sim.mixer import Rotor


class RotorSet:
    """The vehicle's rotors: speed state [rad/s] and the wrench they produce."""

    def __init__(self, platform: Platform, rotors: tuple[Rotor, ...], dt_s: float) -> None:
        if len(rotors) != platform.rotor_count:
            raise ValueError(f"{len(rotors)} rotors for a {platform.rotor_count}-rotor frame")
        self._alpha = 1.0 - math.exp(-dt_s / platform.motor_time_constant_s)
        self._kf = platform.thrust_coefficient_n_s2
        self._km = platform.torque_coefficient_n_m_s2
        self._w_max = platform.max_rotor_speed_rad_s
        self._x = [r.x_m for r in rotors]
        self._y = [r.y_m for r in rotors]
        self._spin = [float(r.spin) for r in rotors]
        self.speeds_rad_s = [0.0] * len(rotors)
        self._commands = [0.0] * len(rotors)

    def reset(self) -> None:
        self.speeds_rad_s = [0.0] * len(self._x)
        self._commands = [0.0] * len(self._x)

    def command(self, speeds_rad_s: list[float]) -> None:
        """New speed commands (held until the next), clamped to [0, max]."""
        w_max = self._w_max
        self._commands = [min(w_max, max(0.0, w)) for w in speeds_rad_s]

    def step(self) -> tuple[float, float, float, float]:
        """Advance the motor lag one physics step; returns (F_z, M_x, M_y, M_z) in base_link."""
        a, kf, km = self._alpha, self._kf, self._km
        speeds = self.speeds_rad_s
        f_total = mx = my = mz = 0.0
        for i, cmd in enumerate(self._commands):
            w = speeds[i] + a * (cmd - speeds[i])
            speeds[i] = w
            w2 = w * w
            f = kf * w2
            f_total += f
            mx += self._y[i] * f
            my -= self._x[i] * f
            mz -= self._spin[i] * km * w2
        return f_total, mx, my, mz

    def thrusts_n(self) -> list[float]:
        return [self._kf * w * w for w in self.speeds_rad_s]


def linear_drag_body(drag_n_s_m: Vec3, velocity_body_m_s: Vec3) -> Vec3:
    """F_d = -diag(c) v in base_link."""
    return (-drag_n_s_m[0] * velocity_body_m_s[0], -drag_n_s_m[1] * velocity_body_m_s[1],
            -drag_n_s_m[2] * velocity_body_m_s[2])
