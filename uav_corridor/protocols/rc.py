"""Attitude/thrust command <-> RC channel pulse widths (the transmitter's stick model).

The ground station flies the vehicle the way a pilot does: sticks in microseconds around a
centre, the onboard flight controller reading roll and pitch sticks as angle setpoints
(`max_tilt_rad` at full deflection), the rudder as a yaw-rate setpoint and the throttle as
collective thrust. Both ends must use the same StickMapping.

Sign conventions (see uav_corridor.control.command): aileron above centre = roll right
(+roll_rad), elevator above centre = nose down (+pitch_rad), rudder above centre = yaw right
(-yaw_rate_rad_s in FLU), throttle low..high = thrust 0..1, gear/arm channel high = armed.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from uav_corridor.control.command import AttitudeThrustCommand


@dataclass(frozen=True)
class StickMapping:
    """Channel assignment and endpoints, as a transmitter module is set up."""

    throttle_channel: int = 0
    aileron_channel: int = 1
    elevator_channel: int = 2
    rudder_channel: int = 3
    arm_channel: int = 4
    low_us: float = 1100.0
    centre_us: float = 1500.0
    high_us: float = 1900.0
    max_tilt_rad: float = 0.5
    max_yaw_rate_rad_s: float = 3.0
    arm_threshold_us: float = 1700.0

    def __post_init__(self) -> None:
        if not self.low_us < self.centre_us < self.high_us:
            raise ValueError("endpoints must satisfy low_us < centre_us < high_us")
        channels = (self.throttle_channel, self.aileron_channel, self.elevator_channel,
                    self.rudder_channel, self.arm_channel)
        if len(set(channels)) != len(channels):
            raise ValueError(f"channel assignment has duplicates: {channels}")
        if self.max_tilt_rad <= 0 or self.max_yaw_rate_rad_s <= 0:
            raise ValueError("max_tilt_rad and max_yaw_rate_rad_s must be positive")

    def _stick_us(self, s: float) -> float:
        s = max(-1.0, min(1.0, s))
        half = (self.high_us - self.centre_us) if s >= 0 else (self.centre_us - self.low_us)
        return self.centre_us + s * half

    def _stick(self, us: float) -> float:
        if us >= self.centre_us:
            s = (us - self.centre_us) / (self.high_us - self.centre_us)
        else:
            s = (us - self.centre_us) / (self.centre_us - self.low_us)
        return max(-1.0, min(1.0, s))

    def command_to_us(self, cmd: AttitudeThrustCommand) -> dict[int, float]:
        """Pulse widths for every mapped channel; the command must be finite."""
        cmd.require_finite()
        thrust = max(0.0, min(1.0, cmd.thrust))
        return {
            self.throttle_channel: self.low_us + thrust * (self.high_us - self.low_us),
            self.aileron_channel: self._stick_us(cmd.roll_rad / self.max_tilt_rad),
            self.elevator_channel: self._stick_us(cmd.pitch_rad / self.max_tilt_rad),
            self.rudder_channel: self._stick_us(-cmd.yaw_rate_rad_s / self.max_yaw_rate_rad_s),
            self.arm_channel: self.high_us if cmd.armed else self.low_us,
        }

    def us_to_command(self, us: Mapping[int, float], stamp_s: float) -> AttitudeThrustCommand:
        """Decode pulse widths; missing channels raise KeyError, non-finite ValueError."""
        values = [us[c] for c in (self.throttle_channel, self.aileron_channel,
                                  self.elevator_channel, self.rudder_channel,
                                  self.arm_channel)]
        if not all(math.isfinite(v) for v in values):
            raise ValueError("non-finite channel value")
        throttle, aileron, elevator, rudder, arm = values
        thrust = (throttle - self.low_us) / (self.high_us - self.low_us)
        return AttitudeThrustCommand(
            stamp_s=stamp_s,
            roll_rad=self._stick(aileron) * self.max_tilt_rad,
            pitch_rad=self._stick(elevator) * self.max_tilt_rad,
            yaw_rate_rad_s=-self._stick(rudder) * self.max_yaw_rate_rad_s,
            thrust=max(0.0, min(1.0, thrust)),
            armed=arm >= self.arm_threshold_us,
        )
