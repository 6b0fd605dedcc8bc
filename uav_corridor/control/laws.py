"""Position control laws: world-frame position/velocity error -> desired acceleration, and
the map from a desired acceleration to roll, pitch and collective thrust given the yaw.

Both laws work per world axis (ENU) on plain floats: a tick is a few microseconds of Python.

- `CascadedPid`: position P -> velocity setpoint (saturated) -> velocity PID -> acceleration,
  with feed-forward of the reference velocity and acceleration and conditional-integration
  anti-windup (an integrator freezes while the output is saturated in its direction).
- `SlidingMode`: s = e_v + lambda e_p + kappa sigma (sigma = integral of e_p), a = a_ref -
  lambda e_v - kappa e_p - k sat(s / phi) - eta s: a boundary-layer sliding-mode law with an
  integral term for the constant disturbance (thrust-model error).

`thrust_and_attitude` turns the acceleration into the command with the tilt and thrust
limits (seed ch. 1: the thrust points along body z; roll and pitch tilt it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

from uav_corridor.common.constants import GRAVITY_M_S2
from uav_corridor.util.config import param

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class AxisGains:
    """Gains of one axis group (horizontal x/y share one set, vertical z has its own)."""

    pos_p_1_s: float = param(1.5, "position gain: velocity setpoint per metre of error",
                             min=0.0, unit="1/s")
    vel_p_1_s: float = param(3.0, "velocity gain: acceleration per m/s of error", min=0.0,
                             unit="1/s")
    vel_i_1_s2: float = param(1.0, "velocity integral gain", min=0.0, unit="1/s^2")
    vel_d: float = param(0.0, "velocity derivative gain (on the measured velocity)",
                         min=0.0)
    integral_limit_m_s2: float = param(2.0, "integrator output limit", min=0.0,
                                       unit="m/s^2")
    max_speed_m_s: float = param(1.0, "velocity setpoint limit", min=0.01, unit="m/s")


@dataclass(frozen=True)
class VerticalGains(AxisGains):
    """The z axis: stiffer, and its integrator absorbs the hover-thrust error."""

    pos_p_1_s: float = param(2.0, "position gain: velocity setpoint per metre of error",
                             min=0.0, unit="1/s")
    vel_p_1_s: float = param(4.0, "velocity gain: acceleration per m/s of error", min=0.0,
                             unit="1/s")
    vel_i_1_s2: float = param(2.0, "velocity integral gain", min=0.0, unit="1/s^2")
    integral_limit_m_s2: float = param(3.0, "integrator output limit", min=0.0,
                                       unit="m/s^2")
    max_speed_m_s: float = param(0.8, "velocity setpoint limit", min=0.01, unit="m/s")


@dataclass(frozen=True)
class PidGains:
    horizontal: AxisGains = field(default_factory=AxisGains)
    vertical: VerticalGains = field(default_factory=VerticalGains)


@dataclass(frozen=True)
class SlidingModeGains:
    """s = e_v + lambda e_p + kappa sigma; a = a_ref - lambda e_v - kappa e_p - k sat(s/phi)
    - eta s (per axis group)."""

    lambda_xy_1_s: float = param(1.8, "sliding-surface slope, horizontal", min=0.01,
                                 unit="1/s")
    lambda_z_1_s: float = param(2.2, "sliding-surface slope, vertical", min=0.01, unit="1/s")
    kappa_xy_1_s2: float = param(0.6, "integral weight in the surface, horizontal", min=0.0,
                                 unit="1/s^2")
    kappa_z_1_s2: float = param(1.2, "integral weight in the surface, vertical", min=0.0,
                                unit="1/s^2")
    k_xy_m_s2: float = param(1.0, "switching gain, horizontal", min=0.0, unit="m/s^2")
    k_z_m_s2: float = param(1.5, "switching gain, vertical", min=0.0, unit="m/s^2")
    eta_xy_1_s: float = param(2.0, "linear reaching gain, horizontal", min=0.0, unit="1/s")
    eta_z_1_s: float = param(3.0, "linear reaching gain, vertical", min=0.0, unit="1/s")
    boundary_m_s: float = param(0.3, "boundary-layer width phi (chattering)", min=1e-3,
                                unit="m/s")
    integral_limit_m_s: float = param(0.5, "limit of kappa*sigma", min=0.0, unit="m/s")


@dataclass(frozen=True)
class Limits:
    max_tilt_rad: float = param(0.35, "tilt limit of the command", min=0.01, max=1.2,
                                unit="rad")
    max_accel_xy_m_s2: float = param(4.0, "horizontal acceleration limit", min=0.1,
                                     unit="m/s^2")
    max_accel_up_m_s2: float = param(4.0, "upward acceleration limit", min=0.1, unit="m/s^2")
    max_accel_down_m_s2: float = param(3.0, "downward acceleration limit (< g)", min=0.1,
                                       max=9.0, unit="m/s^2")
    min_thrust: float = param(0.05, "thrust floor in flight (fraction of max)", min=0.0,
                              max=0.5)
    max_thrust: float = param(0.9, "thrust ceiling (fraction of max)", min=0.1, max=1.0)
    max_yaw_rate_rad_s: float = param(1.0, "yaw-rate command limit", min=0.0, unit="rad/s")
    yaw_p_1_s: float = param(2.0, "heading gain: yaw rate per radian of error", min=0.0,
                             unit="1/s")


@dataclass(frozen=True)
class Saturation:
    """Which outputs hit a limit this tick (per axis x, y, z), for anti-windup."""

    x: bool
    y: bool
    z: bool

    def axis(self, i: int) -> bool:
        return (self.x, self.y, self.z)[i]


NO_SATURATION = Saturation(False, False, False)


@dataclass(frozen=True)
class AttitudeThrust:
    roll_rad: float
    pitch_rad: float
    thrust: float
    saturation: Saturation


def _clip(v: float, lo: float, hi: float) -> float:
    return lo if v < lo else hi if v > hi else v


def thrust_and_attitude(accel: Vec3, yaw_rad: float, max_accel_thrust_m_s2: float,
                        limits: Limits) -> AttitudeThrust:
    """Desired world acceleration -> roll, pitch (ZYX, FLU/ENU) and thrust fraction.

    F/m = a + g z; the body z axis is aligned with it. In the yaw-aligned frame with
    F/m = (f_x, f_y, f_z): pitch = atan2(f_x, f_z), roll = atan2(-f_y, hypot(f_x, f_z)),
    thrust = |F/m| / (T_max/m). Vertical acceleration has priority: the horizontal part is
    scaled down to respect the tilt limit and the thrust ceiling.
    """
    ax, ay, az = accel
    sat_x = sat_y = sat_z = False
    az_c = _clip(az, -limits.max_accel_down_m_s2, limits.max_accel_up_m_s2)
    sat_z = az_c != az
    fz = az_c + GRAVITY_M_S2
    fz_max = limits.max_thrust * max_accel_thrust_m_s2
    fz_min = limits.min_thrust * max_accel_thrust_m_s2
    if fz > fz_max or fz < fz_min:
        fz, sat_z = _clip(fz, fz_min, fz_max), True
    h = math.hypot(ax, ay)
    h_max = min(limits.max_accel_xy_m_s2, fz * math.tan(limits.max_tilt_rad),
                math.sqrt(max(fz_max * fz_max - fz * fz, 0.0)))
    if h > h_max:
        scale = h_max / h
        ax, ay = ax * scale, ay * scale
        sat_x = sat_y = True
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    fx_b = c * ax + s * ay
    fy_b = -s * ax + c * ay
    pitch = math.atan2(fx_b, fz)
    roll = math.atan2(-fy_b, math.hypot(fx_b, fz))
    thrust = math.sqrt(ax * ax + ay * ay + fz * fz) / max_accel_thrust_m_s2
    return AttitudeThrust(roll, pitch, _clip(thrust, limits.min_thrust, limits.max_thrust),
                          Saturation(sat_x, sat_y, sat_z))


class Law(Protocol):
    def acceleration(self, pos_err: Vec3, vel: Vec3, ref_vel: Vec3, ref_acc: Vec3,
                     dt_s: float) -> Vec3: ...

    def update_integrators(self, pos_err: Vec3, vel_err: Vec3, dt_s: float,
                           saturation: Saturation) -> None: ...

    def reset(self) -> None: ...


class CascadedPid:
    """Position P -> velocity setpoint -> velocity PID -> acceleration (world frame)."""

    def __init__(self, gains: PidGains) -> None:
        self.gains = gains
        self._axes = (gains.horizontal, gains.horizontal, gains.vertical)
        self.reset()

    def reset(self) -> None:
        self.integral = [0.0, 0.0, 0.0]
        self._prev_vel: Vec3 | None = None
        self.last_vel_err: Vec3 = (0.0, 0.0, 0.0)

    def _velocity_setpoint(self, pos_err: Vec3, ref_vel: Vec3) -> Vec3:
        h, v = self.gains.horizontal, self.gains.vertical
        vx = h.pos_p_1_s * pos_err[0]
        vy = h.pos_p_1_s * pos_err[1]
        speed = math.hypot(vx, vy)
        if speed > h.max_speed_m_s:
            vx, vy = vx * h.max_speed_m_s / speed, vy * h.max_speed_m_s / speed
        vz = _clip(v.pos_p_1_s * pos_err[2], -v.max_speed_m_s, v.max_speed_m_s)
        return ref_vel[0] + vx, ref_vel[1] + vy, ref_vel[2] + vz

    def acceleration(self, pos_err: Vec3, vel: Vec3, ref_vel: Vec3, ref_acc: Vec3,
                     dt_s: float) -> Vec3:
        v_sp = self._velocity_setpoint(pos_err, ref_vel)
        out = []
        vel_err = []
        for i in range(3):
            g = self._axes[i]
            e = v_sp[i] - vel[i]
            vel_err.append(e)
            d = 0.0
            if g.vel_d and self._prev_vel is not None and dt_s > 0:
                d = -g.vel_d * (vel[i] - self._prev_vel[i]) / dt_s
            out.append(ref_acc[i] + g.vel_p_1_s * e + self.integral[i] + d)
        self._prev_vel = vel
        self.last_vel_err = (vel_err[0], vel_err[1], vel_err[2])
        return out[0], out[1], out[2]

    def update_integrators(self, pos_err: Vec3, vel_err: Vec3, dt_s: float,
                           saturation: Saturation) -> None:
        del pos_err
        for i in range(3):
            g = self._axes[i]
            e = vel_err[i]
            step = g.vel_i_1_s2 * e * dt_s
            if saturation.axis(i) and step * self.integral[i] >= 0 and step != 0:
                continue  # conditional integration: do not wind up into the limit
            self.integral[i] = _clip(self.integral[i] + step, -g.integral_limit_m_s2,
                                     g.integral_limit_m_s2)


class SlidingMode:
    """Boundary-layer sliding-mode position control with an integral term (per axis)."""

    def __init__(self, gains: SlidingModeGains) -> None:
        self.gains = gains
        g = gains
        self._lam = (g.lambda_xy_1_s, g.lambda_xy_1_s, g.lambda_z_1_s)
        self._kap = (g.kappa_xy_1_s2, g.kappa_xy_1_s2, g.kappa_z_1_s2)
        self._k = (g.k_xy_m_s2, g.k_xy_m_s2, g.k_z_m_s2)
        self._eta = (g.eta_xy_1_s, g.eta_xy_1_s, g.eta_z_1_s)
        self.reset()

    def reset(self) -> None:
        self.sigma = [0.0, 0.0, 0.0]  # integral of the position error (e = p_ref - p)
        self.last_vel_err: Vec3 = (0.0, 0.0, 0.0)

    def surface(self, pos_err: Vec3, vel_err: Vec3) -> Vec3:
        """s per axis, written in reference-minus-measurement errors (s > 0: too low/slow)."""
        return tuple(vel_err[i] + self._lam[i] * pos_err[i] + self._kap[i] * self.sigma[i]
                     for i in range(3))  # type: ignore[return-value]

    def acceleration(self, pos_err: Vec3, vel: Vec3, ref_vel: Vec3, ref_acc: Vec3,
                     dt_s: float) -> Vec3:
        vel_err = (ref_vel[0] - vel[0], ref_vel[1] - vel[1], ref_vel[2] - vel[2])
        self.last_vel_err = vel_err
        s = self.surface(pos_err, vel_err)
        phi = self.gains.boundary_m_s
        out = []
        for i in range(3):
            switching = self._k[i] * _clip(s[i] / phi, -1.0, 1.0)
            out.append(ref_acc[i] + self._lam[i] * vel_err[i] + self._kap[i] * pos_err[i]
                       + switching + self._eta[i] * s[i])
        return out[0], out[1], out[2]

    def update_integrators(self, pos_err: Vec3, vel_err: Vec3, dt_s: float,
                           saturation: Saturation) -> None:
        del vel_err
        limit = self.gains.integral_limit_m_s
        for i in range(3):
            step = pos_err[i] * dt_s
            if saturation.axis(i) and step * self.sigma[i] >= 0 and step != 0:
                continue
            if self._kap[i] > 0:
                bound = limit / self._kap[i]
                self.sigma[i] = _clip(self.sigma[i] + step, -bound, bound)


def wrap_angle(a: float) -> float:
    """Angle into [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def yaw_of_quaternion(q_xyzw: tuple[float, float, float, float]) -> float:
    """ZYX yaw of a body->world unit quaternion (x, y, z, w)."""
    x, y, z, w = q_xyzw
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
