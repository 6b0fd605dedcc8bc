"""A small vehicle model for controller tests: point mass, first-order attitude and thrust
response (the onboard attitude loop), linear drag. Not the project's simulator."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from uav_corridor.common.command import AttitudeThrustCommand
from uav_corridor.control.controller import State


class Plant:
    def __init__(self, mass_kg: float, max_thrust_n: float, tau_s: float = 0.05,
                 position_m: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> None:
        self.mass_kg, self.max_thrust_n, self.tau_s = mass_kg, max_thrust_n, tau_s
        self.p = np.array(position_m, float)
        self.v = np.zeros(3)
        self.roll = self.pitch = self.yaw = 0.0
        self.thrust_n = 0.0

    def step(self, cmd: AttitudeThrustCommand, dt: float) -> None:
        k = dt / self.tau_s
        self.roll += k * (cmd.roll_rad - self.roll)
        self.pitch += k * (cmd.pitch_rad - self.pitch)
        self.yaw += cmd.yaw_rate_rad_s * dt
        target = cmd.thrust * self.max_thrust_n if cmd.armed else 0.0
        self.thrust_n += k * (target - self.thrust_n)
        body_z = self.rotation().as_matrix()[:, 2]
        acc = body_z * self.thrust_n / self.mass_kg - np.array([0, 0, 9.81]) - 0.2 * self.v
        self.v += acc * dt
        self.p += self.v * dt
        if self.p[2] <= 0.0:  # the floor
            self.p[2] = 0.0
            self.v[:] = 0.0

    def rotation(self) -> Rotation:
        return Rotation.from_euler("ZYX", [self.yaw, self.pitch, self.roll])

    def state(self, t_s: float) -> State:
        return State.from_arrays(t_s, self.p, self.v, self.rotation().as_quat())
