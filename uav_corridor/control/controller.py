"""The position controller: flight phases, references, failsafes and one control law.

Pure and clock-free: the caller passes `now_s` (the node's clock, sim time in the closed
loop). Phases:

    disarmed --arm--> idle --takeoff--> takeoff --(climb done)--> hover
    hover --goal--> hover (new point) | --path--> waypoints | --follow_corridor--> corridor
    waypoints / corridor --(done)--> hover;  any airborne phase --land--> landing
    landing --(touchdown)--> disarmed;  airborne + stale odometry --> failsafe
    failsafe --(odometry back)--> hover | --(timeout)--> disarmed

Failsafe: odometry older than `odometry_timeout_s` (or none at all) while airborne, or a
non-finite command: level attitude at the learnt hover thrust for `hold_s`, then a slow
open-loop descent at `descent_thrust_ratio` x hover thrust, then disarm after
`disarm_after_s`. When odometry comes back (and `recover` is set) during the level hold,
the interrupted phase and reference carry on (a dropout); later, hover where it is.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

from uav_corridor.common.command import AttitudeThrustCommand
from uav_corridor.common.constants import GRAVITY_M_S2
from uav_corridor.common.corridor import CorridorGeometry
from uav_corridor.common.measurements import CorridorOffsetMeasurement, StateEstimate
from uav_corridor.control.laws import (
    NO_SATURATION,
    CascadedPid,
    Law,
    Limits,
    PidGains,
    SlidingMode,
    SlidingModeGains,
    thrust_and_attitude,
    wrap_angle,
    yaw_of_quaternion,
)
from uav_corridor.control.reference import (
    Reference,
    Setpoint,
    corridor_centre_line,
    hold,
    path,
)
from uav_corridor.util.config import param

Vec3 = tuple[float, float, float]
LAWS = ("pid", "sliding_mode")


class Phase(enum.Enum):
    DISARMED = "disarmed"
    IDLE = "idle"
    TAKEOFF = "takeoff"
    HOVER = "hover"
    WAYPOINTS = "waypoints"
    CORRIDOR = "corridor"
    LANDING = "landing"
    FAILSAFE = "failsafe"

    @property
    def airborne(self) -> bool:
        return self in _AIRBORNE


_AIRBORNE = {Phase.TAKEOFF, Phase.HOVER, Phase.WAYPOINTS, Phase.CORRIDOR, Phase.LANDING}


class StateError(ValueError):
    """A state estimate with non-finite values (never used for control)."""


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
    hold_s: float = param(1.0, "level hover-thrust hold before descending", min=0.0,
                          unit="s")
    descent_thrust_ratio: float = param(0.92, "descent thrust / hover thrust", min=0.5,
                                        max=1.0)
    disarm_after_s: float = param(8.0, "disarm this long after the failsafe began", min=0.5,
                                  unit="s")
    recover: bool = param(True, "hover again when odometry comes back")
    vision_timeout_s: float = param(0.2, "corridor offsets older than this are ignored",
                                    min=0.01, unit="s")


@dataclass(frozen=True)
class ControllerConfig:
    law: str = param("pid", "control law", choices=LAWS)
    vehicle: VehicleConfig = field(default_factory=VehicleConfig)
    limits: Limits = field(default_factory=Limits)
    pid: PidGains = field(default_factory=PidGains)
    sliding_mode: SlidingModeGains = field(default_factory=SlidingModeGains)
    mission: MissionConfig = field(default_factory=MissionConfig)
    failsafe: FailsafeConfig = field(default_factory=FailsafeConfig)


@dataclass(frozen=True)
class State:
    """What the controller uses of a state estimate (world frame)."""

    stamp_s: float
    position_m: Vec3
    velocity_m_s: Vec3
    yaw_rad: float

    @classmethod
    def from_arrays(cls, stamp_s: float, position_m: Sequence[float],
                    velocity_m_s: Sequence[float],
                    orientation_xyzw: Sequence[float]) -> State:
        values = [stamp_s, *position_m, *velocity_m_s, *orientation_xyzw]
        if len(values) != 11 or not all(math.isfinite(float(v)) for v in values):
            raise StateError("state estimate has non-finite or missing values")
        q = tuple(float(v) for v in orientation_xyzw)
        return cls(float(stamp_s), tuple(float(v) for v in position_m),  # type: ignore[arg-type]
                   tuple(float(v) for v in velocity_m_s),  # type: ignore[arg-type]
                   yaw_of_quaternion(q))  # type: ignore[arg-type]

    @classmethod
    def from_estimate(cls, estimate: StateEstimate) -> State:
        return cls.from_arrays(estimate.stamp_s, estimate.position_m.tolist(),
                               estimate.velocity_m_s.tolist(),
                               estimate.orientation_xyzw.tolist())


@dataclass(frozen=True)
class TickResult:
    command: AttitudeThrustCommand
    phase: Phase
    setpoint: Setpoint | None
    position_error_m: Vec3
    reason: str


@dataclass(frozen=True)
class Reply:
    ok: bool
    message: str


class PositionController:
    """Phases + reference + control law -> one attitude/thrust command per tick."""

    def __init__(self, config: ControllerConfig, corridor: CorridorGeometry) -> None:
        self.config = config
        self.corridor = corridor
        self.max_accel_m_s2 = config.vehicle.max_thrust_n / config.vehicle.mass_kg
        if self.max_accel_m_s2 * config.limits.max_thrust <= GRAVITY_M_S2:
            raise ValueError(f"max_thrust {config.limits.max_thrust:.2f} x "
                             f"{config.vehicle.max_thrust_n} N cannot lift "
                             f"{config.vehicle.mass_kg} kg")
        self.law: Law = (CascadedPid(config.pid) if config.law == "pid"
                         else SlidingMode(config.sliding_mode))
        self.phase = Phase.DISARMED
        self.state: State | None = None
        self.reference: Reference | None = None
        self._offset: tuple[float, float, float] | None = None  # (y_r, z_r, stamp)
        self._last_tick_s: float | None = None
        self._failsafe_start_s = 0.0
        self._interrupted: tuple[Phase, Reference | None] | None = None
        self._armed_at_s = float("-inf")
        self._takeoff_at_s = float("-inf")
        self._touchdown_since_s: float | None = None
        self._takeoff_from_z_m = 0.0
        self._takeoff_need_m = 0.0  # climb required by the takeoff check
        self._yaw_hold = 0.0
        self.takeoff_aborts = 0

    # --- inputs ------------------------------------------------------------------------------
    def update_state(self, state: State) -> None:
        self.state = state

    def update_corridor_offset(self, offset: CorridorOffsetMeasurement) -> None:
        y_r, z_r, stamp_s = offset.y_r, offset.z_r, offset.stamp_s
        if not all(math.isfinite(v) for v in (y_r, z_r, stamp_s)):
            raise StateError("corridor offset is not finite")
        self._offset = (y_r, z_r, stamp_s)

    def odometry_fresh(self, now_s: float) -> bool:
        """The latest odometry is at most `odometry_timeout_s` old - and no more than that
        ahead of our clock: a stamp from the future is a broken clock, not fresh data."""
        if self.state is None:
            return False
        age = now_s - self.state.stamp_s
        timeout = self.config.failsafe.odometry_timeout_s
        return -timeout <= age <= timeout

    @property
    def failsafe_start_s(self) -> float:
        """When the current (or last) failsafe began."""
        return self._failsafe_start_s

    @property
    def hover_thrust(self) -> float:
        """Thrust fraction that holds the weight, including what the z integrator learnt."""
        learnt = self.law.integral[2] if isinstance(self.law, CascadedPid) else 0.0
        if not math.isfinite(learnt):
            learnt = 0.0
        return (GRAVITY_M_S2 + learnt) / self.max_accel_m_s2

    # --- requests (services, goal, path) -----------------------------------------------------
    def arm(self, arm: bool, now_s: float) -> Reply:
        if not arm:
            was = self.phase
            self._enter(Phase.DISARMED)
            return Reply(True, "disarmed" + (" IN FLIGHT" if was.airborne else ""))
        if self.phase is Phase.IDLE:
            return Reply(True, "already armed")
        if self.phase is not Phase.DISARMED:
            return Reply(False, f"cannot arm: phase is {self.phase.value}")
        if not self.odometry_fresh(now_s):
            return Reply(False, "cannot arm: no fresh odometry")
        self._yaw_hold = self.state.yaw_rad  # type: ignore[union-attr]
        self._armed_at_s = now_s
        self._enter(Phase.IDLE)
        return Reply(True, "armed")

    def takeoff(self, now_s: float) -> Reply:
        if self.phase is not Phase.IDLE:
            return Reply(False, f"cannot take off: phase is {self.phase.value} (arm first)")
        if not self.odometry_fresh(now_s):
            return Reply(False, "cannot take off: no fresh odometry")
        m = self.config.mission
        p = self.state.position_m  # type: ignore[union-attr]
        target = (p[0], p[1], m.ground_z_m + m.takeoff_height_m)
        self.law.reset()
        self._takeoff_at_s = max(now_s, self._armed_at_s + m.arm_settle_s)
        self._takeoff_from_z_m = p[2]
        self.reference = path(p, [target], self._yaw_hold, self._takeoff_at_s,
                              m.climb_speed_m_s, m.max_accel_m_s2, kind="takeoff")
        reference_climb = self.reference.sample(self._takeoff_at_s + m.takeoff_check_s) \
            .position_m[2] - p[2]
        self._takeoff_need_m = min(m.takeoff_min_climb_m, 0.5 * reference_climb)
        self._enter(Phase.TAKEOFF)
        wait = self._takeoff_at_s - now_s
        return Reply(True, f"taking off to z = {target[2]:.2f} m"
                     + (f" in {wait:.2f} s (arming)" if wait > 0 else ""))

    def land(self, now_s: float) -> Reply:
        if not (self.phase.airborne or self.phase is Phase.FAILSAFE):
            if self.phase is Phase.IDLE:
                self._enter(Phase.DISARMED)
                return Reply(True, "on the ground: disarmed")
            return Reply(False, f"cannot land: phase is {self.phase.value}")
        if self.phase is Phase.FAILSAFE or self.state is None:
            return Reply(False, "failsafe is descending already")
        m = self.config.mission
        here = self._setpoint_or_state(now_s)
        below = (here[0], here[1], m.ground_z_m - 0.2)
        self.reference = path(here, [below], self._yaw_hold, now_s, m.descent_speed_m_s,
                              m.max_accel_m_s2, kind="land")
        self._touchdown_since_s = None
        self._enter(Phase.LANDING)
        return Reply(True, "landing")

    def goto(self, point: Sequence[float], yaw_rad: float | None, now_s: float) -> Reply:
        if not self._can_fly():
            return Reply(False, f"goal ignored: phase is {self.phase.value}")
        m = self.config.mission
        if yaw_rad is not None:
            self._yaw_hold = yaw_rad
        self.reference = path(self._setpoint_or_state(now_s), [point], self._yaw_hold, now_s,
                              m.cruise_speed_m_s, m.max_accel_m_s2, kind="goal")
        self._enter(Phase.HOVER)
        return Reply(True, "flying to goal")

    def follow_path(self, waypoints: Sequence[Sequence[float]], now_s: float) -> Reply:
        if not self._can_fly():
            return Reply(False, f"path ignored: phase is {self.phase.value}")
        m = self.config.mission
        self.reference = path(self._setpoint_or_state(now_s), waypoints, self._yaw_hold, now_s,
                              m.cruise_speed_m_s, m.max_accel_m_s2, kind="waypoints")
        self._enter(Phase.WAYPOINTS)
        return Reply(True, f"following {len(waypoints)} waypoints")

    def follow_corridor(self, now_s: float) -> Reply:
        if not self._can_fly():
            return Reply(False, f"cannot follow the corridor: phase is {self.phase.value}")
        m = self.config.mission
        here = self._setpoint_or_state(now_s)
        ref = corridor_centre_line(self.corridor, here, now_s, m.corridor_speed_m_s,
                                   m.max_accel_m_s2, m.corridor_end_margin_m)
        # first glide onto the centre line at the entrance-abreast point, then along it
        self.reference = path(here, [ref.segments[0].start, ref.goal_m], ref.yaw_rad, now_s,
                              m.corridor_speed_m_s, m.max_accel_m_s2, kind="corridor")
        self._yaw_hold = ref.yaw_rad
        self._enter(Phase.CORRIDOR)
        x_end = self.corridor.length_m - m.corridor_end_margin_m
        return Reply(True, f"following the corridor to x = {x_end:.1f} m (corridor frame)")

    def _can_fly(self) -> bool:
        return self.phase in (Phase.HOVER, Phase.WAYPOINTS, Phase.CORRIDOR, Phase.TAKEOFF)

    def _setpoint_or_state(self, now_s: float) -> Vec3:
        if self.reference is not None and self.phase.airborne:
            return self.reference.sample(now_s).position_m
        assert self.state is not None
        return self.state.position_m

    def _enter(self, phase: Phase) -> None:
        if phase is Phase.DISARMED:
            self.reference = None
            self.law.reset()
        self.phase = phase

    # --- the tick ----------------------------------------------------------------------------
    def tick(self, now_s: float) -> TickResult:
        dt = 0.0 if self._last_tick_s is None else min(max(now_s - self._last_tick_s, 0.0),
                                                        0.05)
        self._last_tick_s = now_s
        fresh = self.odometry_fresh(now_s)
        on_ground = self.phase is Phase.IDLE or (self.phase is Phase.TAKEOFF
                                                 and now_s < self._takeoff_at_s)
        if on_ground:
            cmd = AttitudeThrustCommand(self._stamp(now_s), 0.0, 0.0, 0.0,
                                        self.config.mission.idle_thrust, True)
            return self._result(cmd, None, "armed on the ground")
        if self.phase.airborne and not fresh:
            self._start_failsafe(now_s)
        if self.phase is Phase.FAILSAFE:
            return self._failsafe_tick(now_s, fresh)
        if self.phase is Phase.DISARMED:
            return self._result(AttitudeThrustCommand.disarmed(self._stamp(now_s)), None,
                                "disarmed")
        return self._fly(now_s, dt)

    def _stamp(self, now_s: float) -> float:
        return self.state.stamp_s if self.state is not None else now_s

    def _result(self, cmd: AttitudeThrustCommand, sp: Setpoint | None, reason: str,
                err: Vec3 = (0.0, 0.0, 0.0)) -> TickResult:
        return TickResult(cmd, self.phase, sp, err, reason)

    def _measured_position(self, now_s: float) -> Vec3:
        """Odometry position; in the corridor phase the lateral/vertical corridor offsets
        from vision replace the mocap ones while they are fresh."""
        assert self.state is not None
        p = self.state.position_m
        off = self._offset
        if self.phase is not Phase.CORRIDOR or off is None or \
                now_s - off[2] > self.config.failsafe.vision_timeout_s:
            return p
        g = self.corridor
        c = g.to_corridor(p)
        world = g.to_world((float(c[0]), off[0] * g.half_width_m, off[1] * g.half_height_m))
        return float(world[0]), float(world[1]), float(world[2])

    def _fly(self, now_s: float, dt: float) -> TickResult:
        assert self.state is not None and self.reference is not None
        sp = self.reference.sample(now_s)
        p = self._measured_position(now_s)
        v = self.state.velocity_m_s
        err = (sp.position_m[0] - p[0], sp.position_m[1] - p[1], sp.position_m[2] - p[2])
        acc = self.law.acceleration(err, v, sp.velocity_m_s, sp.accel_m_s2, dt)
        out = thrust_and_attitude(acc, self.state.yaw_rad, self.max_accel_m_s2,
                                  self.config.limits)
        lim = self.config.limits
        yaw_rate = max(-lim.max_yaw_rate_rad_s, min(lim.max_yaw_rate_rad_s, lim.yaw_p_1_s
                       * wrap_angle(sp.yaw_rad - self.state.yaw_rad)))
        cmd = AttitudeThrustCommand(self.state.stamp_s, out.roll_rad, out.pitch_rad, yaw_rate,
                                    out.thrust, True)
        if not cmd.is_finite():
            self._start_failsafe(now_s)
            self._interrupted = None  # do not resume what produced a non-finite command
            self.law.reset()  # whatever went non-finite must not come back
            return self._failsafe_tick(now_s, fresh=False, reason="non-finite command")
        if self._takeoff_failed(now_s):
            self.takeoff_aborts += 1
            self._enter(Phase.DISARMED)
            return self._result(AttitudeThrustCommand.disarmed(self.state.stamp_s), None,
                                "takeoff aborted: the vehicle did not leave the ground "
                                "(not armed by its flight controller?)")
        self.law.update_integrators(err, self.law.last_vel_err, dt, out.saturation
                                    if dt > 0 else NO_SATURATION)
        self._advance(now_s, sp)
        return self._result(cmd, sp, self.reference.kind if self.reference else "", err)

    def _advance(self, now_s: float, sp: Setpoint) -> None:
        """Phase transitions when a reference is done or the vehicle touched down."""
        assert self.reference is not None and self.state is not None
        if self.phase is Phase.LANDING:
            m = self.config.mission
            low = self.state.position_m[2] - m.ground_z_m < m.touchdown_height_m
            slow = abs(self.state.velocity_m_s[2]) < m.touchdown_speed_m_s
            if low and slow:
                if self._touchdown_since_s is None:
                    self._touchdown_since_s = now_s
                if now_s - self._touchdown_since_s >= m.touchdown_time_s:
                    self._enter(Phase.DISARMED)
            else:
                self._touchdown_since_s = None
            return
        if self.phase in (Phase.TAKEOFF, Phase.WAYPOINTS, Phase.CORRIDOR) and \
                self.reference.finished(now_s):
            self.reference = hold(self.reference.goal_m, sp.yaw_rad, now_s)
            self._enter(Phase.HOVER)

    def _takeoff_failed(self, now_s: float) -> bool:
        """A vehicle still on the ground `takeoff_check_s` into the climb was never armed by
        its flight controller (a lost ARM, a receiver failsafe on the ground): flying the
        rest of the mission on the reference's time would be a mission on the floor."""
        if self.phase is not Phase.TAKEOFF or \
                now_s < self._takeoff_at_s + self.config.mission.takeoff_check_s:
            return False
        assert self.state is not None
        return self.state.position_m[2] - self._takeoff_from_z_m < self._takeoff_need_m

    def _start_failsafe(self, now_s: float) -> None:
        self._interrupted = (self.phase, self.reference) \
            if self.phase.airborne and self.reference is not None else None
        self._failsafe_start_s = now_s
        self._enter(Phase.FAILSAFE)

    def _failsafe_tick(self, now_s: float, fresh: bool, reason: str = "") -> TickResult:
        fs = self.config.failsafe
        elapsed = now_s - self._failsafe_start_s
        if fresh and fs.recover and elapsed > 0 and self.state is not None:
            if self._interrupted is not None and elapsed < fs.hold_s:
                self.phase, self.reference = self._interrupted  # a dropout: carry on
            else:
                self.reference = hold(self.state.position_m, self._yaw_hold, now_s)
                self._enter(Phase.HOVER)
            self._interrupted = None
            return self._fly(now_s, 0.0)
        if elapsed >= fs.disarm_after_s:
            self._enter(Phase.DISARMED)
            return self._result(AttitudeThrustCommand.disarmed(now_s), None,
                                "failsafe timeout: disarmed")
        hover = min(max(self.hover_thrust, 0.0), self.config.limits.max_thrust)
        if elapsed < fs.hold_s:
            thrust, what = hover, "failsafe: level hold"
        else:
            thrust, what = hover * fs.descent_thrust_ratio, "failsafe: descending"
        cmd = AttitudeThrustCommand(now_s, 0.0, 0.0, 0.0, thrust, True)
        return self._result(cmd, None, reason or what)
