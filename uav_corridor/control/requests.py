"""The position controller's requests: arm, take off, land, a goal, a path, the corridor.

A mixin of `control.controller.PositionController` (which holds the state these methods
read and change); each returns a `Reply` (refused in the wrong phase, with the reason).
"""

from __future__ import annotations

from collections.abc import Sequence

from uav_corridor.common.corridor import CorridorGeometry
from uav_corridor.control.config import ControllerConfig
from uav_corridor.control.laws import Law
from uav_corridor.control.phases import NotFlyingCause, Phase, Reply, State
from uav_corridor.control.plan import (
    AT_END_M,
    CorridorPlan,
    PlanReference,
    corridor_plan,
    plan_legs,
)
from uav_corridor.control.reference import (
    Reference,
    ReferenceKind,
    corridor_centre_line,
    path,
)
from uav_corridor.control.takeoff import TakeoffGuard

Vec3 = tuple[float, float, float]


class ControllerRequests:
    """What a caller may ask of the controller (services, /controller/goal, /path)."""

    config: ControllerConfig
    corridor: CorridorGeometry
    law: Law
    phase: Phase
    state: State | None
    reference: Reference | None
    takeoff_guard: TakeoffGuard
    not_flying_cause: NotFlyingCause | None
    _yaw_hold: float
    _touchdown_since_s: float | None
    plan: CorridorPlan | None = None
    _plan_home_x: float = 0.0
    _plan_back = False

    def _resolve_start(self, now_s: float) -> bool:
        raise NotImplementedError

    def odometry_fresh(self, now_s: float) -> bool:
        raise NotImplementedError

    def _enter(self, phase: Phase) -> None:
        raise NotImplementedError

    def arm(self, arm: bool, now_s: float) -> Reply:
        self._resolve_start(now_s)
        if not arm:
            was = self.phase
            self._enter(Phase.DISARMED)
            return Reply(True, "disarmed" + (" IN FLIGHT" if was.airborne else ""))
        if self.phase is Phase.IDLE:
            return Reply(True, "already armed")
        if self.phase is Phase.STARTING:
            return Reply(False, "cannot arm: no fresh odometry")
        if self.phase is not Phase.DISARMED:
            return Reply(False, f"cannot arm: phase is {self.phase.value}")
        if not self.odometry_fresh(now_s):
            return Reply(False, "cannot arm: no fresh odometry")
        self._yaw_hold = self.state.yaw_rad  # type: ignore[union-attr]
        self.takeoff_guard.armed(now_s)
        self.not_flying_cause = None
        self._enter(Phase.IDLE)
        return Reply(True, "armed")

    def takeoff(self, now_s: float) -> Reply:
        if self.phase is not Phase.IDLE:
            return Reply(False, f"cannot take off: phase is {self.phase.value} (arm first)")
        if not self.odometry_fresh(now_s):
            return Reply(False, "cannot take off: no fresh odometry")
        self.law.reset()
        self._start_climb(self.takeoff_guard.planned_start_s(now_s))
        self._enter(Phase.TAKEOFF)
        wait = self.takeoff_guard.start_s - now_s
        return Reply(True, f"taking off to z = {self.reference.goal_m[2]:.2f} m"  # type: ignore[union-attr]
                     + (f" in {wait:.2f} s (arming)" if wait > 0 else ""))

    def _start_climb(self, at_s: float) -> None:
        m = self.config.mission
        p = self.state.position_m  # type: ignore[union-attr]
        target = (p[0], p[1], m.ground_z_m + m.takeoff_height_m)
        self.reference = path(p, [target], self._yaw_hold, at_s, m.climb_speed_m_s,
                              m.max_accel_m_s2, kind=ReferenceKind.TAKEOFF)
        self.takeoff_guard.climb_from(at_s, p[2], self.reference)

    def land(self, now_s: float) -> Reply:
        if self.phase is Phase.NOT_FLYING:
            return Reply(True, "descending already (not flying as commanded)")
        if not (self.phase.airborne or self.phase is Phase.FAILSAFE):
            if self.phase is Phase.IDLE:
                self._enter(Phase.DISARMED)
                return Reply(True, "on the ground: disarmed")
            return Reply(False, f"cannot land: phase is {self.phase.value}")
        if self.phase is Phase.FAILSAFE or self.state is None:
            return Reply(False, "failsafe is descending already")
        self._descend_from(self._setpoint_or_state(now_s), now_s, ReferenceKind.LAND)
        self._enter(Phase.LANDING)
        return Reply(True, "landing")

    def _descend_from(self, here: Vec3, now_s: float, kind: ReferenceKind) -> None:
        m = self.config.mission
        below = (here[0], here[1], m.ground_z_m - 0.2)
        self.reference = path(here, [below], self._yaw_hold, now_s, m.descent_speed_m_s,
                              m.max_accel_m_s2, kind=kind)
        self._touchdown_since_s = None

    def goto(self, point: Sequence[float], yaw_rad: float | None, now_s: float) -> Reply:
        if not self._can_fly():
            return Reply(False, f"goal ignored: phase is {self.phase.value}")
        m = self.config.mission
        if yaw_rad is not None:
            self._yaw_hold = yaw_rad
        self.reference = path(self._setpoint_or_state(now_s), [point], self._yaw_hold, now_s,
                              m.cruise_speed_m_s, m.max_accel_m_s2, kind=ReferenceKind.GOAL)
        self._enter(Phase.HOVER)
        return Reply(True, "flying to goal")

    def follow_path(self, waypoints: Sequence[Sequence[float]], now_s: float) -> Reply:
        if not self._can_fly():
            return Reply(False, f"path ignored: phase is {self.phase.value}")
        m = self.config.mission
        self.reference = path(self._setpoint_or_state(now_s), waypoints, self._yaw_hold, now_s,
                              m.cruise_speed_m_s, m.max_accel_m_s2,
                              kind=ReferenceKind.WAYPOINTS)
        self._enter(Phase.WAYPOINTS)
        return Reply(True, f"following {len(waypoints)} waypoints")

    def follow_corridor(self, now_s: float) -> Reply:
        if not self._can_fly():
            return Reply(False, f"cannot follow the corridor: phase is {self.phase.value}")
        if self.config.plan.shape == "offsets":
            return self._follow_plan(now_s)
        m = self.config.mission
        here = self._setpoint_or_state(now_s)
        ref = corridor_centre_line(self.corridor, here, now_s, m.corridor_speed_m_s,
                                   m.max_accel_m_s2, m.corridor_end_margin_m)
        # first glide onto the centre line at the entrance-abreast point, then along it
        self.reference = path(here, [ref.segments[0].start, ref.goal_m], ref.yaw_rad, now_s,
                              m.corridor_speed_m_s, m.max_accel_m_s2,
                              kind=ReferenceKind.CORRIDOR)
        self._yaw_hold = ref.yaw_rad
        self._enter(Phase.CORRIDOR)
        x_end = self.corridor.length_m - m.corridor_end_margin_m
        return Reply(True, f"following the corridor to x = {x_end:.1f} m (corridor frame)")

    def _follow_plan(self, now_s: float) -> Reply:
        """The plan (`control.plan`): in to its far end, or, from there, back to where the
        way in started; the heading stays along the corridor (the vehicle reverses)."""
        m, g = self.config.mission, self.corridor
        here = self._setpoint_or_state(now_s)
        start = g.to_corridor(here)
        if self.plan is None or (not self._plan_back and start[0] <= self._plan_home_x
                                 + AT_END_M) or start[0] < min(self._plan_home_x, 0.0) - 1.0:
            self.plan = corridor_plan(g, self.config.plan, start)  # a new way in from here
            self._plan_home_x, self._plan_back = float(start[0]), False
        x_from, x_to, self._plan_back = plan_legs(g, self.plan, here, self._plan_home_x,
                                                  self._plan_back)
        self.reference = PlanReference(g, self.plan, x_from, x_to, now_s,
                                       m.corridor_speed_m_s, m.max_accel_m_s2)
        self._yaw_hold = g.yaw_rad
        self._enter(Phase.CORRIDOR)
        way = "in" if x_to > x_from else "back"
        return Reply(True, f"flying the corridor plan {way} to x = {x_to:.1f} m (corridor "
                     "frame)")

    def _can_fly(self) -> bool:
        return self.phase in (Phase.HOVER, Phase.WAYPOINTS, Phase.CORRIDOR, Phase.TAKEOFF)

    def _setpoint_or_state(self, now_s: float) -> Vec3:
        if self.reference is not None and self.phase.airborne:
            return self.reference.sample(now_s).position_m
        assert self.state is not None
        return self.state.position_m
