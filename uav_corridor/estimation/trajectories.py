"""Known trajectories with exact derivatives, sampled like a mocap stream (tests, benchmark).

`corridor_sinusoids` is the issue's corridor-flight-like reference: a sinusoid per axis
(along the corridor, lateral, vertical) with peak accelerations up to 2.5 m/s^2, plus a slow
yaw oscillation, sampled at 100 Hz with timing jitter and 1 mm Gaussian position noise.
`synthetic_commands` gives the attitude/thrust commands that produce its acceleration, at
the controller's 200 Hz, with the small errors a real attitude loop leaves.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from uav_corridor.common.command import AttitudeThrustCommand
from uav_corridor.common.measurements import PoseMeasurement
from uav_corridor.estimation.known_input import attitude_thrust_for_acceleration


@dataclass(frozen=True)
class Sinusoid:
    """x(t) = offset + amplitude sin(omega t + phase), per axis."""

    amplitude_m: float
    omega_rad_s: float
    phase_rad: float = 0.0
    offset_m: float = 0.0

    @property
    def peak_accel_m_s2(self) -> float:
        return self.amplitude_m * self.omega_rad_s ** 2


#: x along the corridor (peak 2.5 m/s, 2.5 m/s^2), y lateral (1.35 m/s^2), z vertical
#: (1.2 m/s^2): a corridor flight swings far along the corridor and little across it.
CORRIDOR_AXES: tuple[Sinusoid, Sinusoid, Sinusoid] = (
    Sinusoid(2.5, 1.0, 0.0, 8.0),
    Sinusoid(0.6, 1.5, 0.7, 0.0),
    Sinusoid(0.3, 2.0, 1.9, 1.25),
)
#: Every axis near 2.5 m/s^2 at 2-2.2 rad/s (jerk ~5 m/s^3): the stress case.
AGGRESSIVE_AXES: tuple[Sinusoid, Sinusoid, Sinusoid] = (
    Sinusoid(2.5, 1.0, 0.0, 8.0),
    Sinusoid(0.6, 2.0, 0.7, 0.0),
    Sinusoid(0.5, 2.2, 1.9, 1.25),
)


@dataclass(frozen=True)
class Truth:
    """Exact states at times t_s (N,): world positions, velocities, accelerations (N, 3)."""

    t_s: np.ndarray
    position_m: np.ndarray
    velocity_m_s: np.ndarray
    acceleration_m_s2: np.ndarray
    yaw_rad: np.ndarray


def sinusoid_truth(t_s: np.ndarray, axes: tuple[Sinusoid, ...] = CORRIDOR_AXES,
                   yaw_amplitude_rad: float = 0.3, yaw_omega_rad_s: float = 0.4) -> Truth:
    t = np.asarray(t_s, float)[:, None]
    amp = np.array([a.amplitude_m for a in axes])
    omega = np.array([a.omega_rad_s for a in axes])
    arg = omega * t + np.array([a.phase_rad for a in axes])
    position = np.array([a.offset_m for a in axes]) + amp * np.sin(arg)
    velocity = amp * omega * np.cos(arg)
    acceleration = -amp * omega ** 2 * np.sin(arg)
    yaw = yaw_amplitude_rad * np.sin(yaw_omega_rad_s * t[:, 0])
    return Truth(t[:, 0], position, velocity, acceleration, yaw)


def sample_times(duration_s: float, rate_hz: float = 100.0, jitter_s: float = 0.0015,
                 rng: np.random.Generator | None = None, start_s: float = 0.0) -> np.ndarray:
    """Sample times at `rate_hz` with uniform jitter (never reordering), like mocap."""
    rng = rng or np.random.default_rng(0)
    nominal = start_s + np.arange(0.0, duration_s, 1.0 / rate_hz)
    half = min(jitter_s, 0.45 / rate_hz)
    return nominal + rng.uniform(-half, half, nominal.size)


def measurements(truth: Truth, noise_m: float = 0.001,
                 rng: np.random.Generator | None = None) -> list[PoseMeasurement]:
    """Noisy mocap poses of a trajectory (orientation from its yaw, level attitude)."""
    rng = rng or np.random.default_rng(1)
    noisy = truth.position_m + rng.normal(0.0, noise_m, truth.position_m.shape)
    quats = Rotation.from_euler("z", truth.yaw_rad[:, None]).as_quat()
    return [PoseMeasurement(float(t), p, q) for t, p, q in zip(truth.t_s, noisy, quats,
                                                              strict=True)]


def synthetic_commands(duration_s: float, max_thrust_accel_m_s2: float,
                       rate_hz: float = 200.0, attitude_noise_rad: float = 0.005,
                       thrust_noise: float = 0.005, thrust_scale: float = 1.0,
                       lag_s: float = 0.0,
                       rng: np.random.Generator | None = None, start_s: float = 0.0,
                       axes: tuple[Sinusoid, ...] = CORRIDOR_AXES
                       ) -> list[AttitudeThrustCommand]:
    """Commands that fly `sinusoid_truth` (stamp = when each takes effect).

    Each command holds the acceleration of the middle of its period, tilted and scaled with
    Gaussian errors (attitude_noise_rad on roll and pitch, thrust_noise relative);
    `thrust_scale` != 1 models a wrong max-thrust parameter, and `lag_s` a vehicle that
    realises each command lag_s late (the command asks now for the acceleration of later).
    """
    rng = rng or np.random.default_rng(2)
    period = 1.0 / rate_hz
    stamps = start_s + np.arange(0.0, duration_s, period)
    truth = sinusoid_truth(stamps + period / 2 + lag_s, axes)
    out = []
    for t, accel, yaw in zip(stamps, truth.acceleration_m_s2, truth.yaw_rad, strict=True):
        roll, pitch, thrust = attitude_thrust_for_acceleration(accel, float(yaw),
                                                               max_thrust_accel_m_s2)
        roll += rng.normal(0.0, attitude_noise_rad)
        pitch += rng.normal(0.0, attitude_noise_rad)
        thrust *= thrust_scale * (1.0 + rng.normal(0.0, thrust_noise))
        out.append(AttitudeThrustCommand(float(t), roll, pitch, 0.0, thrust, True))
    return out


def open_loop_flight(t_s: float, hover_thrust: float) -> AttitudeThrustCommand:
    """A command plan that moves a vehicle on every axis without a position controller:
    disarmed, armed at idle, climb, brake, then tilting about both axes around hover
    (the simulator's ground-truth checks; `hover_thrust` is the platform's fraction)."""
    if t_s < 0.6:
        return AttitudeThrustCommand(t_s, 0.0, 0.0, 0.0, 0.0, t_s >= 0.3)
    if t_s < 1.6:
        return AttitudeThrustCommand(t_s, 0.0, 0.0, 0.0, 1.25 * hover_thrust, True)
    if t_s < 2.6:
        return AttitudeThrustCommand(t_s, 0.0, 0.0, 0.0, 0.8 * hover_thrust, True)
    s = t_s - 2.6
    return AttitudeThrustCommand(t_s, 0.12 * math.sin(2.5 * s), 0.12 * math.sin(1.7 * s), 0.0,
                                 hover_thrust * (1.0 + 0.03 * math.sin(3.0 * s)), True)
