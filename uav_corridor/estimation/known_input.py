"""The acceleration a commanded attitude and collective thrust imply (the known input).

A multirotor's collective thrust acts along its body z axis, so the world-frame (ENU)
acceleration of the centre of mass is

    a = thrust * max_thrust_accel * R(yaw, pitch, roll) e3 - g e3,

with R = Rz(yaw) Ry(pitch) Rx(roll) (ZYX Euler angles of base_link (FLU) in the world) and
`max_thrust_accel` = max collective thrust / mass. At zero yaw, a positive roll tilts the
thrust to -y and a positive pitch to +x (docs/ARCHITECTURE.md, "Command"). Drag and thrust
errors are what the filter's process noise (or its disturbance state) is for.
"""

from __future__ import annotations

import collections
import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from uav_corridor.common.command import AttitudeThrustCommand
from uav_corridor.common.constants import GRAVITY_M_S2
from uav_corridor.estimation.types import InvalidMeasurementError
from uav_corridor.util.config import param

E3 = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class KnownInputConfig:
    enabled: bool = param(True, "use the commanded attitude and thrust to predict the "
                                "acceleration when a fresh armed command is available")
    max_thrust_accel_m_s2: float = param(
        20.0, "max collective thrust / mass of the vehicle (thrust 1.0 gives this; "
              "the platform preset: micro_quad 20.0)",
        min=1.0, max=200.0, unit="m/s^2")
    gravity_m_s2: float = param(GRAVITY_M_S2, "gravity", min=9.7, max=9.9,
                                unit="m/s^2")
    attitude_source: str = param(
        "command", "tilt of the thrust: the commanded roll/pitch (with the measured yaw), or "
                   "the measured mocap attitude", choices=("command", "mocap"))
    delay_s: float = param(0.0, "time from a command's reception to its effect on the vehicle",
                           min=0.0, max=0.5, unit="s")
    min_spacing_s: float = param(0.0, "a command arriving within this of the previous one "
                                 "replaces it (fewer segments to integrate when commands "
                                 "come faster than they change)", min=0.0, max=0.1, unit="s")
    attitude_lag_s: float = param(0.0, "the tilt follows the commanded roll and pitch "
                                  "through a first-order lag of this time constant (the "
                                  "flight controller's attitude loop; the thrust is taken as "
                                  "it comes)", min=0.0, max=1.0, unit="s")
    timeout_s: float = param(0.1, "a command older than this no longer counts as the input",
                             min=0.001, max=10.0, unit="s")
    min_thrust_accel_m_s2: float = param(
        4.0, "thrust accelerations below this (on the ground, idling) leave the input unused",
        min=0.0, max=100.0, unit="m/s^2")


def commanded_acceleration(cmd: AttitudeThrustCommand, yaw_rad: float,
                           max_thrust_accel_m_s2: float,
                           gravity_m_s2: float = GRAVITY_M_S2) -> np.ndarray:
    """World-frame acceleration (3,) of the commanded tilt and thrust at heading `yaw_rad`."""
    # Third column of Rz(yaw) Ry(pitch) Rx(roll), written out: it runs at the command rate
    # inside the per-packet path, where scipy's Rotation costs ten times the whole product
    # (the tests check it against Rotation.from_euler("ZYX", ...)).
    cr, sr = math.cos(cmd.roll_rad), math.sin(cmd.roll_rad)
    cp, sp = math.cos(cmd.pitch_rad), math.sin(cmd.pitch_rad)
    cy, sy = math.cos(yaw_rad), math.sin(yaw_rad)
    axis = np.array([cy * sp * cr + sy * sr, sy * sp * cr - cy * sr, cp * cr])
    return _thrust_accel(axis, cmd.thrust, max_thrust_accel_m_s2, gravity_m_s2)


def acceleration_from_attitude(orientation_xyzw: np.ndarray, thrust: float,
                               max_thrust_accel_m_s2: float,
                               gravity_m_s2: float = GRAVITY_M_S2) -> np.ndarray:
    """World-frame acceleration (3,) of collective `thrust` (fraction) at a measured
    attitude (unit quaternion body -> world)."""
    x, y, z, w = (float(v) for v in orientation_xyzw)
    # Body z axis in the world: the third column of the quaternion's rotation matrix.
    axis = np.array([2.0 * (x * z + w * y), 2.0 * (y * z - w * x), 1.0 - 2.0 * (x * x + y * y)])
    return _thrust_accel(axis, thrust, max_thrust_accel_m_s2, gravity_m_s2)


def _thrust_accel(axis: np.ndarray, thrust: float, max_thrust_accel_m_s2: float,
                  gravity_m_s2: float) -> np.ndarray:
    accel = thrust * max_thrust_accel_m_s2 * axis
    accel[2] -= gravity_m_s2
    return accel


def attitude_thrust_for_acceleration(
        accel_m_s2: np.ndarray, yaw_rad: float, max_thrust_accel_m_s2: float,
        gravity_m_s2: float = GRAVITY_M_S2) -> tuple[float, float, float]:
    """(roll_rad, pitch_rad, thrust) that produce a world acceleration at heading `yaw_rad`.

    The inverse of `commanded_acceleration` (for synthetic commands and tests); raises
    InvalidMeasurementError when the acceleration asks for no upward thrust at all.
    """
    force = np.asarray(accel_m_s2, float) + gravity_m_s2 * E3
    norm = float(np.linalg.norm(force))
    if norm < 1e-9:
        raise InvalidMeasurementError("free fall: no thrust direction")
    b3 = Rotation.from_euler("z", -yaw_rad).apply(force / norm)  # thrust axis, heading frame
    roll = math.asin(float(np.clip(-b3[1], -1.0, 1.0)))
    pitch = math.atan2(float(b3[0]), float(b3[2]))
    return roll, pitch, norm / max_thrust_accel_m_s2


@dataclass(frozen=True)
class _Held:
    effective_s: float
    command: AttitudeThrustCommand


class CommandHistory:
    """The recent commands, each held from its effective time until the next (zero-order hold).

    `segments(t0, t1)` splits a prediction interval where the command changes, so the filter
    integrates each command over exactly the time it acted.
    """

    def __init__(self, config: KnownInputConfig, max_len: int = 64) -> None:
        self.config = config
        self._held: collections.deque[_Held] = collections.deque(maxlen=max_len)

    def add(self, cmd: AttitudeThrustCommand, receive_s: float) -> None:
        if not cmd.is_finite() or not math.isfinite(receive_s):
            raise InvalidMeasurementError(f"non-finite command {cmd} received at {receive_s}")
        effective = receive_s + self.config.delay_s
        if self._held and effective < self._held[-1].effective_s:
            self._held.clear()  # clock went backwards (bag loop, sim reset)
        cmd = self._lagged(cmd, effective)
        if len(self._held) > 1 and effective - self._held[-1].effective_s < \
                self.config.min_spacing_s:
            self._held[-1] = _Held(self._held[-1].effective_s, cmd)  # the newest value
            return
        self._held.append(_Held(effective, cmd))

    def clear(self) -> None:
        self._held.clear()
        self._tilt = None

    _tilt: tuple[float, float, float] | None = None  # (time, roll, pitch) of the lag filter

    def _lagged(self, cmd: AttitudeThrustCommand, t_s: float) -> AttitudeThrustCommand:
        """The command with its roll and pitch through the first-order attitude lag (reset
        to the command on the ground: disarmed or below min thrust)."""
        tau = self.config.attitude_lag_s
        if tau <= 0:
            return cmd
        if self._usable(cmd) is None or self._tilt is None or t_s < self._tilt[0]:
            self._tilt = (t_s, cmd.roll_rad, cmd.pitch_rad)
            return cmd
        t0, roll, pitch = self._tilt
        k = 1.0 - math.exp(-(t_s - t0) / tau)
        roll, pitch = roll + k * (cmd.roll_rad - roll), pitch + k * (cmd.pitch_rad - pitch)
        self._tilt = (t_s, roll, pitch)
        return dataclasses.replace(cmd, roll_rad=roll, pitch_rad=pitch)

    def segments(self, t0_s: float, t1_s: float
                 ) -> list[tuple[float, AttitudeThrustCommand | None]]:
        """[(duration_s, command or None)] covering (t0, t1]; None where no usable command."""
        if not self.config.enabled:
            return [(t1_s - t0_s, None)]
        while len(self._held) > 1 and self._held[1].effective_s <= t0_s:
            self._held.popleft()  # superseded before this interval starts
        out: list[tuple[float, AttitudeThrustCommand | None]] = []
        start = t0_s
        held = list(self._held)
        for i, item in enumerate(held):
            end = held[i + 1].effective_s if i + 1 < len(held) else math.inf
            if end <= start or item.effective_s >= t1_s:
                continue
            if item.effective_s > start:
                out.append((item.effective_s - start, None))
                start = item.effective_s
            stop = min(end, t1_s, item.effective_s + self.config.timeout_s)
            if stop > start:
                out.append((stop - start, self._usable(item.command)))
                start = stop
        if start < t1_s:
            out.append((t1_s - start, None))
        return _merge(out)

    def _usable(self, cmd: AttitudeThrustCommand) -> AttitudeThrustCommand | None:
        thrust_accel = cmd.thrust * self.config.max_thrust_accel_m_s2
        if not cmd.armed or thrust_accel < self.config.min_thrust_accel_m_s2:
            return None
        return cmd


def _merge(segments: list[tuple[float, AttitudeThrustCommand | None]]
           ) -> list[tuple[float, AttitudeThrustCommand | None]]:
    """Join neighbouring segments with the same command and drop empty ones."""
    out: list[tuple[float, AttitudeThrustCommand | None]] = []
    for duration, cmd in segments:
        if duration <= 0:
            continue
        if out and out[-1][1] is cmd:
            out[-1] = (out[-1][0] + duration, cmd)
        else:
            out.append((duration, cmd))
    return out
