"""The position controller's vocabulary: phases, why a tick commanded what it did, the
state it uses, and what it returns.

Phases:

    starting --(first fresh odometry: on the floor)--> disarmed
    starting --(first fresh odometry: in the air)--> hover (where it is; finding R10)
    disarmed --arm--> idle --takeoff--> takeoff --(climb done)--> hover
    hover --goal--> hover (new point) | --path--> waypoints | --follow_corridor--> corridor
    waypoints / corridor --(done)--> hover;  any airborne phase --land--> landing
    landing --(touchdown)--> disarmed;  airborne + stale odometry --> failsafe
    failsafe --(odometry back)--> the interrupted phase | hover | --(timeout)--> disarmed
    takeoff / hover / waypoints / corridor --(not flying as commanded)--> not_flying
    not_flying --(on the floor)--> disarmed   (finding R5; arming again is the caller's)
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass

from uav_corridor.common.command import AttitudeThrustCommand
from uav_corridor.common.measurements import StateEstimate
from uav_corridor.control.laws import yaw_of_quaternion
from uav_corridor.control.reference import ReferenceKind, Setpoint

Vec3 = tuple[float, float, float]


class Phase(enum.Enum):
    STARTING = "starting"  # no fresh odometry yet: no command at all
    DISARMED = "disarmed"
    IDLE = "idle"
    TAKEOFF = "takeoff"
    HOVER = "hover"
    WAYPOINTS = "waypoints"
    CORRIDOR = "corridor"
    LANDING = "landing"
    FAILSAFE = "failsafe"
    NOT_FLYING = "not_flying"  # stopped commanding flight: down from where it is

    @property
    def airborne(self) -> bool:
        return self in _AIRBORNE

    @property
    def watched(self) -> bool:
        """Phases in which the vehicle must fly as commanded (the not-flying check)."""
        return self in _WATCHED


_AIRBORNE = {Phase.TAKEOFF, Phase.HOVER, Phase.WAYPOINTS, Phase.CORRIDOR, Phase.LANDING,
             Phase.NOT_FLYING}
_WATCHED = {Phase.TAKEOFF, Phase.HOVER, Phase.WAYPOINTS, Phase.CORRIDOR}


class TickReason(enum.Enum):
    """Why a tick commanded what it did (one per tick, on /diagnostics as `reason`)."""

    STARTING = "starting: waiting for fresh odometry"
    RESUMED_IN_FLIGHT = "started in the air: hovering where it is"
    DISARMED = "disarmed"
    ARMED_ON_GROUND = "armed on the ground"
    WAITING_FOR_ARMED = "waiting for the vehicle to report armed"
    FLYING = "flying the reference"
    FAILSAFE_HOLD = "failsafe: level hold"
    FAILSAFE_DESCENT = "failsafe: descending"
    FAILSAFE_TIMEOUT = "failsafe timeout: disarmed"
    NON_FINITE = "non-finite command"
    TAKEOFF_ABORTED = ("takeoff aborted: the vehicle did not leave the ground (not armed by "
                       "its flight controller?)")
    ARM_NOT_CONFIRMED = "takeoff aborted: the vehicle did not report armed"
    NOT_FLYING_DESCENT = "not flying as commanded: descending from where it is"
    NOT_FLYING_DISARMED = "not flying as commanded: disarmed on the floor"

    @property
    def aborts_takeoff(self) -> bool:
        return self in (TickReason.TAKEOFF_ABORTED, TickReason.ARM_NOT_CONFIRMED)

    @property
    def failsafe(self) -> bool:
        return self in (TickReason.FAILSAFE_HOLD, TickReason.FAILSAFE_DESCENT,
                        TickReason.NON_FINITE)


class NotFlyingCause(enum.Enum):
    """What the not-flying check saw (finding R5)."""

    NO_CLIMB = "no climb under climb thrust"
    DESCENT = "a descent under hover thrust"
    VEHICLE_DISARMED = "the vehicle reports disarmed"


class StateError(ValueError):
    """A state estimate with non-finite values (never used for control)."""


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
    """One tick: the command (None while `starting`: nothing is sent), why, and the
    reference it flew."""

    command: AttitudeThrustCommand | None
    phase: Phase
    setpoint: Setpoint | None
    position_error_m: Vec3
    reason: TickReason
    reference: ReferenceKind | None = None

    @property
    def text(self) -> str:
        """`reason`, with the reference's kind while flying one."""
        if self.reason is TickReason.FLYING and self.reference is not None:
            return f"flying: {self.reference.value}"
        return self.reason.value


@dataclass(frozen=True)
class Reply:
    ok: bool
    message: str
