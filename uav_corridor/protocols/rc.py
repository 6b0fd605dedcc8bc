"""Attitude/thrust command <-> RC channel pulse widths (the transmitter's stick model).

The ground station flies the vehicle the way a pilot does: sticks in microseconds around a
centre, the onboard flight controller reading roll and pitch sticks as angle setpoints
(`max_tilt_rad` at full deflection), the rudder as a yaw-rate setpoint and the throttle as
collective thrust. Both ends must use the same StickMapping.

Sign conventions (see uav_corridor.common.command): aileron above centre = roll right
(+roll_rad), elevator above centre = nose down (+pitch_rad), rudder above centre = yaw right
(-yaw_rate_rad_s in FLU), throttle low..high = thrust 0..1, gear/arm channel high = armed.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from uav_corridor.common.command import AttitudeThrustCommand
from uav_corridor.util.config import param


@dataclass(frozen=True)
class StickMapping:
    """Channel assignment and endpoints, as a transmitter module is set up.

    Fields are `param(...)` fields so that a node can declare them as a parameter group.
    """

    throttle_channel: int = param(0, "channel of the throttle (collective thrust)", min=0,
                                  max=15)
    aileron_channel: int = param(1, "channel of the aileron stick (roll angle)", min=0, max=15)
    elevator_channel: int = param(2, "channel of the elevator stick (pitch angle)", min=0,
                                  max=15)
    rudder_channel: int = param(3, "channel of the rudder stick (yaw rate)", min=0, max=15)
    arm_channel: int = param(4, "channel of the arm switch (gear)", min=0, max=15)
    low_us: float = param(1100.0, "stick endpoint low (throttle 0, full left/down)",
                          min=800.0, max=2200.0, unit="us")
    centre_us: float = param(1500.0, "stick centre", min=800.0, max=2200.0, unit="us")
    high_us: float = param(1900.0, "stick endpoint high (full throttle, full right/up)",
                           min=800.0, max=2200.0, unit="us")
    max_tilt_rad: float = param(0.5, "roll/pitch angle at full stick deflection", min=0.01,
                                max=1.5, unit="rad")
    max_yaw_rate_rad_s: float = param(3.0, "yaw rate at full rudder", min=0.01, max=20.0,
                                      unit="rad/s")
    arm_threshold_us: float = param(1700.0, "arm channel above this = armed", min=800.0,
                                    max=2200.0, unit="us")

    def __post_init__(self) -> None:
        if not self.low_us < self.centre_us < self.high_us:
            raise ValueError("endpoints must satisfy low_us < centre_us < high_us")
        channels = self.channels
        if len(set(channels)) != len(channels):
            raise ValueError(f"channel assignment has duplicates: {channels}")
        if self.max_tilt_rad <= 0 or self.max_yaw_rate_rad_s <= 0:
            raise ValueError("max_tilt_rad and max_yaw_rate_rad_s must be positive")
        if not self.centre_us < self.arm_threshold_us <= self.high_us:
            raise ValueError("arm_threshold_us must lie between centre_us and high_us")

    @property
    def channels(self) -> tuple[int, int, int, int, int]:
        return (self.throttle_channel, self.aileron_channel, self.elevator_channel,
                self.rudder_channel, self.arm_channel)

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
        values = [us[c] for c in self.channels]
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
