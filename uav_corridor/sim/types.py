"""Result types of the simulator that other layers consume (no PyBullet import here)."""

from __future__ import annotations

from dataclasses import dataclass

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]


@dataclass(frozen=True)
class GroundTruth:
    """The true state: pose and velocity in the world (ENU), body rates in base_link (FLU)."""

    stamp_s: float
    position_m: Vec3
    orientation_xyzw: Quat
    velocity_m_s: Vec3
    angular_velocity_rad_s: Vec3
    rotor_speeds_rad_s: tuple[float, ...]
    armed: bool


@dataclass(frozen=True)
class ContactEvent:
    """A new contact between the vehicle and a world body (position on the body, world)."""

    stamp_s: float
    body: str
    kind: str
    position_m: Vec3
    speed_m_s: float
    normal_force_n: float
    crash: bool
