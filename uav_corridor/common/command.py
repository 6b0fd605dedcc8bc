"""The command the onboard flight controller takes: attitude and collective thrust.

Angles are ZYX Euler angles of the body (FLU) in the world (ENU): positive roll banks to the
right (right side down), positive pitch puts the nose down (accelerates forward), positive yaw
rate turns counter-clockwise seen from above (to the left). `thrust` is the collective
thrust as a fraction of the vehicle's maximum (0..1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass


class NonFiniteCommandError(ValueError):
    """A command with a NaN or infinite field: never sent to the vehicle."""


@dataclass(frozen=True)
class AttitudeThrustCommand:
    stamp_s: float
    roll_rad: float
    pitch_rad: float
    yaw_rate_rad_s: float
    thrust: float
    armed: bool

    def is_finite(self) -> bool:
        return all(math.isfinite(v) for v in (self.roll_rad, self.pitch_rad,
                                              self.yaw_rate_rad_s, self.thrust))

    def require_finite(self) -> AttitudeThrustCommand:
        if not self.is_finite():
            raise NonFiniteCommandError(f"non-finite command: {self}")
        return self

    @classmethod
    def disarmed(cls, stamp_s: float = 0.0) -> AttitudeThrustCommand:
        return cls(stamp_s, 0.0, 0.0, 0.0, 0.0, False)
