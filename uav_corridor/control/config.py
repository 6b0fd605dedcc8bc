"""The position controller's configuration: vehicle, mission, failsafes, the not-flying check.

Every field is a node parameter of position_controller (`param`: description and range).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from uav_corridor.control.laws import Limits, PidGains, SlidingModeGains
from uav_corridor.control.plan import CorridorPlanConfig
from uav_corridor.util.config import param

LAWS = ("pid", "sliding_mode")


@dataclass(frozen=True)
class VehicleConfig:
    mass_kg: float = param(0.5, "vehicle mass (overridden by `platform`)", min=0.01,
                           unit="kg")
    max_thrust_n: float = param(12.0, "maximum collective thrust (overridden by `platform`)",
                                min=0.01, unit="N")


@dataclass(frozen=True)
class MissionConfig:
    takeoff_height_m: float = param(1.0, "hover height above ground after takeoff", min=0.1,
                                    unit="m")
    ground_z_m: float = param(0.0, "world z of the floor", unit="m")
    climb_speed_m_s: float = param(0.5, "takeoff climb speed", min=0.05, unit="m/s")
    descent_speed_m_s: float = param(0.3, "landing descent speed", min=0.05, unit="m/s")
    cruise_speed_m_s: float = param(0.5, "speed along goals and waypoints", min=0.05,
                                    unit="m/s")
    max_accel_m_s2: float = param(1.0, "acceleration of the reference profiles", min=0.05,
                                  unit="m/s^2")
    corridor_speed_m_s: float = param(0.4, "speed along the corridor centre line", min=0.05,
                                      unit="m/s")
    corridor_end_margin_m: float = param(1.0, "stop this far before the corridor end",
                                         min=0.0, unit="m")
    touchdown_height_m: float = param(0.08, "height above ground that counts as landed",
                                      min=0.0, unit="m")
    touchdown_speed_m_s: float = param(0.15, "vertical speed below which landed", min=0.0,
                                       unit="m/s")
    touchdown_time_s: float = param(0.4, "time on the ground before disarming", min=0.0,
                                    unit="s")
    idle_thrust: float = param(0.0, "thrust while armed on the ground", min=0.0, max=0.3)
    arm_settle_s: float = param(0.5, "time at idle thrust after arming before a takeoff "
                                "starts (flight controllers arm only at low throttle)",
                                min=0.0, max=5.0, unit="s")
    arm_confirm_timeout_s: float = param(
        5.0, "with a radio link that reports the vehicle's arming (MAVLink HEARTBEAT), the "
        "takeoff waits at idle thrust until the vehicle reports armed; not armed this long "
        "after the arm request: the takeoff is aborted (disarmed, counted)", min=0.5,
        max=60.0, unit="s")
    takeoff_check_s: float = param(2.0, "time into the climb by which the vehicle must have "
                                   "left the ground, or the takeoff is aborted (disarmed)",
                                   min=0.1, max=30.0, unit="s")
    takeoff_min_climb_m: float = param(0.1, "climb that counts as having left the ground (at "
                                       "most half the reference's climb by the check)",
                                       min=0.01, unit="m")


@dataclass(frozen=True)
class FailsafeConfig:
    odometry_timeout_s: float = param(0.1, "odometry older than this is stale", min=0.005,
                                      unit="s")
    max_odometry_lead_s: float = param(
        0.5, "odometry stamped further ahead of the node clock than this means a broken clock "
        "(treated as stale); a smaller lead is the clock arriving late (a /clock subscriber "
        "starved on a loaded machine), the data being fresh", min=0.0, unit="s")
    hold_s: float = param(1.0, "level hover-thrust hold before descending", min=0.0,
                          unit="s")
    descent_thrust_ratio: float = param(0.92, "descent thrust / hover thrust", min=0.5,
                                        max=1.0)
    disarm_after_s: float = param(8.0, "disarm this long after the failsafe began", min=0.5,
                                  unit="s")
    recover: bool = param(True, "hover again when odometry comes back")
    vision_timeout_s: float = param(0.2, "corridor offsets older than this are ignored",
                                    min=0.01, unit="s")
    velocity_decay_s: float = param(
        0.0, "in the level hold, brake the last velocity estimate as if it decayed to zero "
        "with this time constant (commanded acceleration -v0/tau exp(-t/tau)): no position "
        "left (vision lost in the corridor), the vehicle stops instead of coasting; 0 = "
        "level", min=0.0, max=10.0, unit="s")
    resume_in_flight: bool = param(
        True, "a controller (re)started while its first fresh odometry shows the vehicle in "
        "the air (above mission.touchdown_height_m, or above half of it and faster than "
        "touchdown_speed_m_s) "
        "hovers where it is; false: it starts disarmed and commands a disarm")


@dataclass(frozen=True)
class NotFlyingConfig:
    """"Commanded to fly, not flying": the vertical acceleration the vehicle shows (second
    differences of the odometry position) against what the commanded thrust gives."""

    enabled: bool = param(True, "watch for a vehicle that does not fly as commanded (a "
                          "receiver failsafe, a disarm the ground station did not ask for)")
    window_s: float = param(0.6, "window over which the measured and the expected vertical "
                            "acceleration are compared", min=0.1, max=5.0, unit="s")
    accel_deficit_m_s2: float = param(
        3.0, "not flying once the vehicle accelerates upward this much less than its "
        "commanded thrust should make it (no climb under climb thrust, a descent under hover "
        "thrust), weighted over the window", min=0.5, max=20.0, unit="m/s^2")
    confirm_s: float = param(0.1, "the deficit must last this long", min=0.0, max=5.0,
                             unit="s")


@dataclass(frozen=True)
class ControllerConfig:
    law: str = param("pid", "control law", choices=LAWS)
    vehicle: VehicleConfig = field(default_factory=VehicleConfig)
    limits: Limits = field(default_factory=Limits)
    pid: PidGains = field(default_factory=PidGains)
    sliding_mode: SlidingModeGains = field(default_factory=SlidingModeGains)
    mission: MissionConfig = field(default_factory=MissionConfig)
    failsafe: FailsafeConfig = field(default_factory=FailsafeConfig)
    not_flying: NotFlyingConfig = field(default_factory=NotFlyingConfig)
    plan: CorridorPlanConfig = field(default_factory=CorridorPlanConfig)


def vehicle_of_platform(platform: str) -> VehicleConfig:
    """Mass and maximum thrust of a platform preset (config/platforms/<name>.yaml)."""
    from uav_corridor.common.platform import load_platform

    preset = load_platform(platform)
    return VehicleConfig(preset.mass_kg, preset.max_thrust_n)
