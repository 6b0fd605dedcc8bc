"""The onboard flight controller: arming, radio failsafe, attitude and rate control, mixer.

Like a hobby FC in angle (self-levelling) mode: the radio gives roll/pitch angle setpoints,
a yaw-rate setpoint (or, over MAVLink, a heading) and collective thrust as a fraction of the
maximum. Cascade: attitude error (quaternion, body frame) x angle gain -> body-rate setpoint;
rate PID -> angular acceleration, times the inertia (plus the gyroscopic term) -> body
moments; the geometry-derived mixer -> rotor thrusts -> rotor speed commands
w_i = sqrt(f_i / k_f), clamped between the armed idle speed and the maximum.

Arming: armed when the radio requests it while the thrust setpoint is at most
`arm_max_thrust` (no arming at high throttle); disarmed when the request has been away for
`disarm_debounce_s` of valid frames (at once on the floor): a DSM frame has no checksum, and
one damaged frame with the arm switch low must not cut the motors in the air.
Failsafe: no valid frame for `failsafe_timeout_s` -> "descend" (level, a fraction of the
hover thrust, disarm on landing or after `failsafe_disarm_after_s`) or "idle" (disarm at
once), as a receiver's failsafe preset would do. Valid frames again end the failsafe; arming
again needs low thrust.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from uav_corridor.common.platform import Platform
from uav_corridor.sim.fastmath import (
    Quat,
    Vec3,
    cross,
    euler_zyx,
    quat_conj,
    quat_from_euler_zyx,
    quat_mul,
    quat_to_matrix,
)
from uav_corridor.sim.mixer import Mixer
from uav_corridor.sim.radio import RadioCommand
from uav_corridor.util.config import param


@dataclass(frozen=True)
class FlightControllerConfig:
    failsafe_timeout_s: float = param(0.2, "no valid radio frame for this long -> failsafe",
                                      min=0.01, max=5.0, unit="s")
    failsafe_action: str = param("descend", "failsafe: level descent, or motors off at once",
                                 choices=("descend", "idle"))
    failsafe_descent_hover_ratio: float = param(
        0.9, "failsafe descent thrust as a fraction of the hover thrust", min=0.0, max=1.0)
    failsafe_disarm_after_s: float = param(
        10.0, "failsafe descent disarms after this long even without touchdown", min=0.1,
        unit="s")
    arm_max_thrust: float = param(0.1, "arming is accepted only at or below this thrust "
                                  "setpoint (1 = no check)", min=0.0, max=1.0)
    refuse_arm_requests: int = param(
        0, "MAVLink: the first this many ARM_DISARM arm requests are refused (COMMAND_ACK "
        "TEMPORARILY_REJECTED, as failing pre-arm checks do): a test of the ground "
        "station's arming retries", min=0, max=1000)
    disarm_debounce_s: float = param(0.1, "in the air, the arm request must stay off this long "
                                     "before disarming (a switch debounce)", min=0.0, max=2.0,
                                     unit="s")
    idle_speed_ratio: float = param(0.1, "rotor speed while armed at zero thrust, fraction "
                                    "of the maximum rotor speed", min=0.0, max=0.5)
    integrator_min_hover_ratio: float = param(
        0.5, "the rate integrators run only above this fraction of the hover thrust "
        "(no wind-up on the ground)", min=0.0, max=2.0)


@dataclass(frozen=True)
class ControllerState:
    """What the flight controller reports about itself."""

    armed: bool
    failsafe: bool
    link: bool  # a valid frame within the failsafe timeout
    source: str  # radio that gave the last valid frame ("" before any)


class FlightController:
    """Radio commands + measured attitude/rates -> rotor speed commands (rad/s)."""

    def __init__(self, platform: Platform, mixer: Mixer, config: FlightControllerConfig,
                 dt_s: float) -> None:
        if mixer.rotor_count != platform.rotor_count:
            raise ValueError(f"mixer has {mixer.rotor_count} rotors, platform "
                             f"{platform.name} has {platform.rotor_count}")
        self.platform = platform
        self.mixer = mixer
        self.config = config
        self.dt_s = dt_s
        t = platform.tuning
        self._angle_p = t.angle_p_1_s
        self._rate_p, self._rate_i, self._rate_d = t.rate_p_1_s, t.rate_i_1_s2, t.rate_d
        self._max_rate = t.max_rate_rad_s
        self._i_limit = t.rate_integral_limit_rad
        self._inertia = platform.inertia_kg_m2
        self._kf = platform.thrust_coefficient_n_s2
        self._w_max = platform.max_rotor_speed_rad_s
        self._w_idle = config.idle_speed_ratio * self._w_max
        self._f_idle = self._kf * self._w_idle ** 2
        self._f_max = platform.max_rotor_thrust_n
        self._max_thrust = platform.max_thrust_n
        self._hover = platform.hover_thrust_fraction
        self.arm_count = 0
        self.failsafe_count = 0
        self.reset()

    def reset(self) -> None:
        """Disarmed, no link, integrators cleared (power-on state)."""
        self.armed = False
        self.failsafe = False
        self._last: RadioCommand | None = None
        self._failsafe_since_s = 0.0
        self._disarm_request_since_s: float | None = None
        self._integral = [0.0, 0.0, 0.0]
        self._prev_rates: Vec3 | None = None

    def receive(self, radio: RadioCommand) -> None:
        """A valid frame from a radio (its command stamp is the receive time)."""
        self._last = radio

    def state(self, t_s: float) -> ControllerState:
        link = self._last is not None and \
            t_s - self._last.command.stamp_s <= self.config.failsafe_timeout_s
        return ControllerState(self.armed, self.failsafe, link,
                               self._last.source if self._last else "")

    def _setpoint(self, t_s: float, landed: bool) -> tuple[float, float, float, float,
                                                           float | None] | None:
        """(roll, pitch, yaw rate, thrust, heading or None), or None when disarmed."""
        last = self._last
        if last is not None and t_s - last.command.stamp_s <= self.config.failsafe_timeout_s:
            self.failsafe = False
            cmd = last.command
            if cmd.armed:
                self._disarm_request_since_s = None
                if not self.armed and cmd.thrust <= self.config.arm_max_thrust:
                    self.armed = True
                    self.arm_count += 1
            elif self.armed:
                since = self._disarm_request_since_s
                if since is None:
                    since = self._disarm_request_since_s = t_s
                if landed or t_s - since >= self.config.disarm_debounce_s:
                    self._disarm()
            if not self.armed:
                return None
            return cmd.roll_rad, cmd.pitch_rad, cmd.yaw_rate_rad_s, cmd.thrust, last.yaw_rad
        if not self.armed:
            return None
        if not self.failsafe:
            self.failsafe = True
            self.failsafe_count += 1
            self._failsafe_since_s = t_s
        if self.config.failsafe_action == "idle" or landed or \
                t_s - self._failsafe_since_s >= self.config.failsafe_disarm_after_s:
            self._disarm()
            return None
        return 0.0, 0.0, 0.0, self.config.failsafe_descent_hover_ratio * self._hover, None

    def _disarm(self) -> None:
        self.armed = False
        self._disarm_request_since_s = None
        self._integral = [0.0, 0.0, 0.0]
        self._prev_rates = None

    def update(self, t_s: float, orientation_xyzw: Quat, body_rates_rad_s: Vec3,
               landed: bool = False) -> list[float]:
        """One control step: rotor speed commands [rad/s] (all zero when disarmed).

        `orientation_xyzw`: base_link in world; `body_rates_rad_s`: angular velocity in
        base_link (FLU); `landed`: the vehicle rests on the floor (ends a failsafe descent).
        """
        sp = self._setpoint(t_s, landed)
        n = self.mixer.rotor_count
        if sp is None:
            return [0.0] * n
        roll_sp, pitch_sp, yaw_rate_sp, thrust, heading = sp
        q = orientation_xyzw
        yaw = euler_zyx(q)[0]
        target = quat_from_euler_zyx(yaw if heading is None else heading, pitch_sp, roll_sp)
        ex, ey, ez, ew = quat_mul(quat_conj(q), target)  # error in the body frame
        sign = 2.0 if ew >= 0 else -2.0  # shortest way round
        r = quat_to_matrix(q)
        # world-z yaw-rate setpoint expressed in the body frame: R^T e_z = third row of R
        kx, ky, kz = self._angle_p
        setpoints = (sign * ex * kx + yaw_rate_sp * r[6], sign * ey * ky + yaw_rate_sp * r[7],
                     sign * ez * kz + yaw_rate_sp * r[8])
        w = body_rates_rad_s
        prev = self._prev_rates if self._prev_rates is not None else w
        self._prev_rates = w
        integrate = thrust >= self.config.integrator_min_hover_ratio * self._hover
        integral, dt = self._integral, self.dt_s
        alpha = []
        for i, (sp_i, limit, w_i, kp, ki, kd, i_lim) in enumerate(zip(
                setpoints, self._max_rate, w, self._rate_p, self._rate_i, self._rate_d,
                self._i_limit, strict=True)):
            err = (limit if sp_i > limit else -limit if sp_i < -limit else sp_i) - w_i
            if integrate:
                acc = integral[i] + err * dt
                integral[i] = i_lim if acc > i_lim else -i_lim if acc < -i_lim else acc
            alpha.append(kp * err + ki * integral[i] - kd * (w_i - prev[i]) / dt)
        ix, iy, iz = self._inertia
        gyro = cross(w, (ix * w[0], iy * w[1], iz * w[2]))
        torque = (ix * alpha[0] + gyro[0], iy * alpha[1] + gyro[1], iz * alpha[2] + gyro[2])
        forces = self.mixer.mix(thrust * self._max_thrust, *torque, self._f_idle, self._f_max)
        kf = self._kf
        return [math.sqrt(f / kf) for f in forces]
