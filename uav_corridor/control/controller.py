"""The position controller: flight phases, references, failsafes and one control law.

Pure and clock-free: the caller passes `now_s` (the node's clock, sim time in the closed
loop). The phases are in `control.phases`; the configuration in `control.config`.

Start-up (finding R10): the controller sends nothing until its first fresh odometry; on the
floor it is then `disarmed`, in the air (a restart in flight) it hovers where the vehicle is.
Failsafe: odometry older than `odometry_timeout_s` (or none at all) while airborne, or a
non-finite command: level attitude at the learnt hover thrust for `hold_s`, then a slow
open-loop descent at `descent_thrust_ratio` x hover thrust, then disarm after
`disarm_after_s`. When odometry comes back (and `recover` is set) during the level hold,
the interrupted phase and reference carry on (a dropout); later, hover where it is.
Arming (R4): with a link that reports the vehicle's arming, the takeoff waits at idle thrust
until it reports armed. Not flying (R5, `control.not_flying`): a vehicle that does not respond
to the thrust is commanded no further: a descent from where it is, disarmed at rest.
"""

from __future__ import annotations

import math

from uav_corridor.common.command import AttitudeThrustCommand
from uav_corridor.common.constants import GRAVITY_M_S2
from uav_corridor.common.corridor import CorridorGeometry
from uav_corridor.common.measurements import CorridorOffsetMeasurement
from uav_corridor.control.arming import VehicleArming
from uav_corridor.control.config import (
    LAWS,
    ControllerConfig,
    FailsafeConfig,
    MissionConfig,
    NotFlyingConfig,
    VehicleConfig,
)
from uav_corridor.control.laws import (
    NO_SATURATION,
    CascadedPid,
    Law,
    SlidingMode,
    thrust_and_attitude,
    wrap_angle,
)
from uav_corridor.control.not_flying import NotFlyingMonitor, expected_accel_m_s2
from uav_corridor.control.phases import (
    NotFlyingCause,
    Phase,
    Reply,
    State,
    StateError,
    TickReason,
    TickResult,
)
from uav_corridor.control.reference import (
    Reference,
    ReferenceKind,
    Setpoint,
    hold,
)
from uav_corridor.control.requests import ControllerRequests
from uav_corridor.control.takeoff import TakeoffGuard

__all__ = ["LAWS", "ControllerConfig", "FailsafeConfig", "MissionConfig", "NotFlyingCause",
           "NotFlyingConfig", "Phase", "PositionController", "Reply", "State", "StateError",
           "TickReason", "TickResult", "VehicleConfig"]

Vec3 = tuple[float, float, float]


class PositionController(ControllerRequests):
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
        m = config.mission
        self.phase = Phase.STARTING
        self.state: State | None = None
        self.reference: Reference | None = None
        self.takeoff_guard = TakeoffGuard(m)
        self.not_flying = NotFlyingMonitor(config.not_flying, m.ground_z_m,
                                           m.touchdown_height_m)
        self.not_flying_cause: NotFlyingCause | None = None
        self._offset: tuple[float, float, float] | None = None  # (y_r, z_r, stamp)
        self._last_tick_s: float | None = None
        self._failsafe_start_s = 0.0
        self._interrupted: tuple[Phase, Reference | None] | None = None
        self._touchdown_since_s: float | None = None
        self._yaw_hold = 0.0
        self._watching = False
        self.resumed_in_flight = 0
        self.not_flying_stops = 0
        self.last_reason = TickReason.STARTING

    # --- inputs ------------------------------------------------------------------------------
    def update_state(self, state: State) -> None:
        self.state = state
        if self._watching:
            self.not_flying.odometry(state.stamp_s, state.position_m[2])

    def update_corridor_offset(self, offset: CorridorOffsetMeasurement) -> None:
        y_r, z_r, stamp_s = offset.y_r, offset.z_r, offset.stamp_s
        if not all(math.isfinite(v) for v in (y_r, z_r, stamp_s)):
            raise StateError("corridor offset is not finite")
        self._offset = (y_r, z_r, stamp_s)

    def update_vehicle_arming(self, report: VehicleArming, now_s: float) -> None:
        """What the radio link says about the vehicle's arming (received at `now_s`)."""
        self.takeoff_guard.report(report, now_s)

    @property
    def takeoff_aborts(self) -> int:
        return self.takeoff_guard.aborts

    def odometry_fresh(self, now_s: float) -> bool:
        """The latest odometry is at most `odometry_timeout_s` old, and no more than
        `max_odometry_lead_s` ahead of our clock (further: a broken clock, not fresh data)."""
        if self.state is None:
            return False
        fs, age = self.config.failsafe, now_s - self.state.stamp_s
        return -fs.max_odometry_lead_s <= age <= fs.odometry_timeout_s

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

    def _in_the_air(self) -> bool:
        """Above the touchdown height, or moving above half of it (resting on the floor,
        the estimate's start-up transient looks like speed)."""
        assert self.state is not None
        m, h = self.config.mission, self.state.position_m[2] - self.config.mission.ground_z_m
        return h >= m.touchdown_height_m or (h >= 0.5 * m.touchdown_height_m and abs(
            self.state.velocity_m_s[2]) >= m.touchdown_speed_m_s)

    def _resolve_start(self, now_s: float) -> bool:
        """`starting` until fresh odometry: then disarmed, or hovering where the vehicle is
        (a restart in flight). True on the tick it resumed in the air."""
        if self.phase is not Phase.STARTING or not self.odometry_fresh(now_s):
            return False
        assert self.state is not None
        self._yaw_hold = self.state.yaw_rad
        if self.config.failsafe.resume_in_flight and self._in_the_air():
            self.resumed_in_flight += 1
            self.reference = hold(self.state.position_m, self._yaw_hold, now_s)
            self._enter(Phase.HOVER)
            return True
        self._enter(Phase.DISARMED)
        return False

    def _enter(self, phase: Phase) -> None:
        if phase is Phase.DISARMED:
            self.reference = None
            self.law.reset()
        self.phase = phase

    # --- what it reports -----------------------------------------------------------------------
    def counts(self) -> dict[str, int]:
        """Events the operator must hear about, counted since the start."""
        return {"takeoff aborts": self.takeoff_aborts,
                "resumed in flight": self.resumed_in_flight,
                "not flying stops": self.not_flying_stops}

    # --- the tick ----------------------------------------------------------------------------
    def tick(self, now_s: float) -> TickResult:
        result = self._tick(now_s)
        self.last_reason = result.reason
        return result

    def _tick(self, now_s: float) -> TickResult:
        dt = 0.0 if self._last_tick_s is None else min(max(now_s - self._last_tick_s, 0.0),
                                                        0.05)
        self._last_tick_s = now_s
        resumed = self._resolve_start(now_s)
        if self.phase is Phase.STARTING:
            return TickResult(None, self.phase, None, (0.0, 0.0, 0.0), TickReason.STARTING)
        fresh = self.odometry_fresh(now_s)
        if self.phase is Phase.IDLE or (self.phase is Phase.TAKEOFF and \
                now_s < self.takeoff_guard.start_s):
            return self._on_the_ground(now_s)
        if self.phase.airborne and not fresh:
            self._start_failsafe(now_s)
        if self.phase is Phase.FAILSAFE:
            return self._failsafe_tick(now_s, fresh)
        if self.phase is Phase.DISARMED:
            return self._result(AttitudeThrustCommand.disarmed(self._stamp(now_s)), None,
                                TickReason.DISARMED)
        result = self._fly(now_s, dt)
        if resumed:
            return TickResult(result.command, result.phase, result.setpoint,
                              result.position_error_m, TickReason.RESUMED_IN_FLIGHT,
                              result.reference)
        return result

    def _on_the_ground(self, now_s: float) -> TickResult:
        """Armed at idle thrust: after arming, and in a takeoff until the climb starts (which
        waits for the vehicle to report armed when the link reports arming)."""
        self._watch(False)
        reason = TickReason.ARMED_ON_GROUND
        if self.phase is Phase.TAKEOFF:
            verdict = self.takeoff_guard.confirmation(now_s)
            if verdict is TickReason.ARM_NOT_CONFIRMED:
                return self._abort_takeoff(now_s, verdict)
            if verdict is TickReason.FLYING:
                self._start_climb(now_s)  # confirmed late: the climb starts now
            elif verdict is TickReason.WAITING_FOR_ARMED:
                reason = verdict
        cmd = AttitudeThrustCommand(self._stamp(now_s), 0.0, 0.0, 0.0,
                                    self.config.mission.idle_thrust, True)
        return self._result(cmd, None, reason)

    def _abort_takeoff(self, now_s: float, reason: TickReason) -> TickResult:
        self.takeoff_guard.aborts += 1
        self._enter(Phase.DISARMED)
        return self._result(AttitudeThrustCommand.disarmed(self._stamp(now_s)), None, reason)

    def _stamp(self, now_s: float) -> float:
        return self.state.stamp_s if self.state is not None else now_s

    def _result(self, cmd: AttitudeThrustCommand, sp: Setpoint | None, reason: TickReason,
                err: Vec3 = (0.0, 0.0, 0.0)) -> TickResult:
        kind = self.reference.kind if self.reference is not None and \
            reason is TickReason.FLYING else None
        return TickResult(cmd, self.phase, sp, err, reason, kind)

    def _measured_position(self, now_s: float) -> Vec3:
        """Odometry position; in the corridor phase the lateral/vertical corridor offsets
        from vision replace the mocap ones while they are fresh."""
        assert self.state is not None
        p = self.state.position_m
        off = self._offset
        if self.phase is not Phase.CORRIDOR or off is None or \
                not self.config.plan.vision_offsets or \
                now_s - off[2] > self.config.failsafe.vision_timeout_s:
            return p
        g = self.corridor
        c = g.to_corridor(p)
        world = g.to_world((float(c[0]), off[0] * g.half_width_m, off[1] * g.half_height_m))
        return float(world[0]), float(world[1]), float(world[2])

    def _fly(self, now_s: float, dt: float) -> TickResult:
        assert self.state is not None and self.reference is not None
        if self.phase is Phase.NOT_FLYING and self._resting():
            self._enter(Phase.DISARMED)
            return self._result(AttitudeThrustCommand.disarmed(self.state.stamp_s), None,
                                TickReason.NOT_FLYING_DISARMED)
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
            return self._failsafe_tick(now_s, fresh=False, reason=TickReason.NON_FINITE)
        if self.takeoff_guard.failed(now_s, self.phase, self.state.position_m[2]):
            return self._abort_takeoff(now_s, TickReason.TAKEOFF_ABORTED)
        stopped = self._check_flying(now_s, cmd)
        if stopped is not None:
            return stopped
        self.law.update_integrators(err, self.law.last_vel_err, dt, out.saturation
                                    if dt > 0 else NO_SATURATION)
        self._advance(now_s, sp)
        reason = TickReason.NOT_FLYING_DESCENT if self.phase is Phase.NOT_FLYING \
            else TickReason.FLYING
        return self._result(cmd, sp, reason, err)

    def _resting(self) -> bool:
        assert self.state is not None
        m = self.config.mission
        return self.state.position_m[2] - m.ground_z_m < m.touchdown_height_m and \
            abs(self.state.velocity_m_s[2]) < m.touchdown_speed_m_s

    def _watch(self, on: bool) -> None:
        if on and not self._watching:
            self.not_flying.reset()
            if self.state is not None:
                self.not_flying.odometry(self.state.stamp_s, self.state.position_m[2])
        self._watching = on

    def _check_flying(self, now_s: float, cmd: AttitudeThrustCommand) -> TickResult | None:
        """Finding R5: stop commanding flight when the vehicle does not fly as commanded."""
        assert self.state is not None
        watched = self.phase.watched and self.config.not_flying.enabled
        self._watch(watched)
        if not watched:
            return None
        z = self.state.position_m[2]
        self.not_flying.command(now_s, expected_accel_m_s2(
            cmd.thrust, cmd.roll_rad, cmd.pitch_rad, self.hover_thrust), z)
        cause = NotFlyingCause.VEHICLE_DISARMED if self.takeoff_guard.vehicle_disarmed() else None
        verdict = self.not_flying.judge()
        if cause is None and verdict.not_flying:
            cause = NotFlyingCause.NO_CLIMB if verdict.resting else NotFlyingCause.DESCENT
        if cause is None:
            return None
        if self.phase is Phase.TAKEOFF and \
                z - self.takeoff_guard.from_z_m < self.takeoff_guard.need_m:
            return self._abort_takeoff(now_s, TickReason.TAKEOFF_ABORTED)  # never lifted
        self.not_flying_stops += 1
        self.not_flying_cause = cause
        self._watch(False)
        self._descend_from(self.state.position_m, now_s, ReferenceKind.LAND)
        self._enter(Phase.NOT_FLYING)
        if self._resting():
            self.law.reset()
            return self._result(AttitudeThrustCommand.disarmed(self.state.stamp_s), None,
                                TickReason.NOT_FLYING_DISARMED)
        return self._fly(now_s, 0.0)

    def _advance(self, now_s: float, sp: Setpoint) -> None:
        """Phase transitions when a reference is done or the vehicle touched down."""
        assert self.reference is not None and self.state is not None
        if self.phase is Phase.LANDING:
            if self._resting():  # low and slow
                if self._touchdown_since_s is None:
                    self._touchdown_since_s = now_s
                if now_s - self._touchdown_since_s >= self.config.mission.touchdown_time_s:
                    self._enter(Phase.DISARMED)
            else:
                self._touchdown_since_s = None
            return
        if self.phase in (Phase.TAKEOFF, Phase.WAYPOINTS, Phase.CORRIDOR) and \
                self.reference.finished(now_s):
            self.reference = hold(self.reference.goal_m, sp.yaw_rad, now_s)
            self._enter(Phase.HOVER)

    def _start_failsafe(self, now_s: float) -> None:
        self._interrupted = (self.phase, self.reference) \
            if self.phase.airborne and self.reference is not None else None
        self._failsafe_start_s = now_s
        self._failsafe_velocity = self.state.velocity_m_s if self.state is not None and \
            self.phase.airborne else (0.0, 0.0, 0.0)
        self._watch(False)
        self._enter(Phase.FAILSAFE)

    def _failsafe_tick(self, now_s: float, fresh: bool,
                       reason: TickReason | None = None) -> TickResult:
        fs = self.config.failsafe
        elapsed = now_s - self._failsafe_start_s
        if fresh and fs.recover and elapsed > 0 and self.state is not None:
            interrupted, self._interrupted = self._interrupted, None
            if interrupted is not None and interrupted[0] is Phase.NOT_FLYING:
                self._descend_from(self.state.position_m, now_s, ReferenceKind.LAND)
                self._enter(Phase.NOT_FLYING)  # never back to flight after not flying
            elif interrupted is not None and elapsed < fs.hold_s:
                self.phase, self.reference = interrupted  # a dropout: carry on
            else:
                self.reference = hold(self.state.position_m, self._yaw_hold, now_s)
                self._enter(Phase.HOVER)
            return self._fly(now_s, 0.0)
        if elapsed >= fs.disarm_after_s:
            self._enter(Phase.DISARMED)
            return self._result(AttitudeThrustCommand.disarmed(now_s), None,
                                TickReason.FAILSAFE_TIMEOUT)
        hover = min(max(self.hover_thrust, 0.0), self.config.limits.max_thrust)
        if elapsed < fs.hold_s:
            thrust, what = hover, TickReason.FAILSAFE_HOLD
        else:
            thrust, what = hover * fs.descent_thrust_ratio, TickReason.FAILSAFE_DESCENT
        roll = pitch = 0.0
        if fs.velocity_decay_s > 0 and elapsed < fs.hold_s and self.state is not None:
            roll, pitch = self._braking(elapsed, fs.velocity_decay_s)
        cmd = AttitudeThrustCommand(now_s, roll, pitch, 0.0, thrust, True)
        return self._result(cmd, None, reason or what)

    _failsafe_velocity: Vec3 = (0.0, 0.0, 0.0)

    def _braking(self, elapsed_s: float, tau_s: float) -> tuple[float, float]:
        """Tilt that brakes the last velocity estimate v0 as v0 exp(-t/tau) would: the
        horizontal acceleration -v0/tau exp(-t/tau) (its integral is -v0)."""
        assert self.state is not None
        k = -math.exp(-elapsed_s / tau_s) / tau_s
        v0 = self._failsafe_velocity
        out = thrust_and_attitude((k * v0[0], k * v0[1], 0.0), self.state.yaw_rad,
                                  self.max_accel_m_s2, self.config.limits)
        return out.roll_rad, out.pitch_rad
