"""The corridor mission as a state machine over the position controller's phases.

arm -> take off to the corridor's mid-height in the MOCA room -> hover -> fly along the
corridor holding its centre line -> hover at the end -> land. With `repeat_until_s` (the
endurance soak) the vehicle instead flies back along its own track to where the first hover
was, hovers and flies the corridor again, until the mission has run that long since the
takeoff; then it lands. The sequencer only decides; the mission node calls the controller's
services (or, for the way back, publishes the path) and feeds back replies and phases.
Mission phases (published for the report): preflight, arming, takeoff, hover_start,
corridor, hover_end, return, landing, done, failed.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from uav_corridor.util.config import param


class MissionPhase(enum.Enum):
    PREFLIGHT = "preflight"
    ARMING = "arming"
    TAKEOFF = "takeoff"
    HOVER_START = "hover_start"
    CORRIDOR = "corridor"
    HOVER_END = "hover_end"
    RETURN = "return"
    LANDING = "landing"
    DONE = "done"
    FAILED = "failed"

    @property
    def finished(self) -> bool:
        return self in (MissionPhase.DONE, MissionPhase.FAILED)


@dataclass(frozen=True)
class MissionPlan:
    hover_start_s: float = param(4.0, "hover after the takeoff before entering the corridor",
                                 min=0.0, max=600.0, unit="s")
    hover_end_s: float = param(4.0, "hover at the corridor's end before landing", min=0.0,
                               max=600.0, unit="s")
    ready_timeout_s: float = param(60.0, "wait this long for fresh odometry and the "
                                   "controller before giving up", min=1.0, unit="s")
    step_timeout_s: float = param(180.0, "longest any one mission step may take", min=1.0,
                                  unit="s")
    max_request_attempts: int = param(5, "service calls tried before the mission fails",
                                      min=1, max=100)
    retry_interval_s: float = param(1.0, "wait after a refused service call before trying "
                                    "again", min=0.0, max=60.0, unit="s")
    repeat_until_s: float = param(0.0, "fly back along the track and through the corridor "
                                  "again while the mission has run less than this since the "
                                  "takeoff (0 = one pass)", min=0.0, max=86400.0, unit="s")


Vec3 = tuple[float, float, float]
#: the way back retraces the corridor track through points this far apart
RETRACE_SPACING_M = 0.5


@dataclass(frozen=True)
class Request:
    """A controller service to call: 'arm', 'takeoff', 'follow_corridor' or 'land'; or
    'return': a path (world frame) to publish to the controller."""

    service: str
    waypoints: tuple[Vec3, ...] = ()


# controller phases (uav_corridor.control.controller.Phase values)
_HOVER, _DISARMED, _FAILSAFE = "hover", "disarmed", "failsafe"


class MissionSequencer:
    def __init__(self, plan: MissionPlan | None = None) -> None:
        self.plan = plan or MissionPlan()
        self.phase = MissionPhase.PREFLIGHT
        self.reason = ""
        self.failsafes = 0
        self.takeoff_aborts = 0
        self._since_s: float | None = None
        self._pending: Request | None = None
        self._attempts = 0
        self._controller = ""
        self._seen_flying = False
        self._retry_at_s = -math.inf
        self.passes = 0
        self._takeoff_s: float | None = None
        self._home: Vec3 | None = None
        self._track: list[Vec3] = []
        self._seen_waypoints = False

    def _enter(self, phase: MissionPhase, now_s: float, reason: str = "") -> None:
        self.phase = phase
        self._since_s = now_s
        self._attempts = 0
        if reason:
            self.reason = reason

    def _request(self, service: str, now_s: float,
                 waypoints: tuple[Vec3, ...] = ()) -> Request | None:
        if self._pending is not None or now_s < self._retry_at_s:
            return None
        self._attempts += 1
        self._pending = Request(service, waypoints)
        return self._pending

    def _record(self, position: Vec3 | None) -> None:
        """Remember the first hover point and the corridor track (for the way back)."""
        if position is None:
            return
        if self.phase is MissionPhase.HOVER_START and self._home is None:
            self._home = position
        elif self.phase is MissionPhase.CORRIDOR and (
                not self._track or math.dist(self._track[-1], position) >= RETRACE_SPACING_M):
            self._track.append(position)

    def _way_back(self) -> tuple[Vec3, ...]:
        back = tuple(reversed(self._track))
        return back + ((self._home,) if self._home is not None else ())

    def on_reply(self, request: Request, success: bool, message: str, now_s: float) -> None:
        """The result of a service call the sequencer asked for."""
        self._pending = None
        self._retry_at_s = now_s + (0.0 if success else self.plan.retry_interval_s)
        if success:
            if request.service == "arm":
                self._enter(MissionPhase.TAKEOFF, now_s)
                self._takeoff_s = now_s
            elif request.service == "takeoff":
                self._seen_flying = True
            elif request.service == "follow_corridor":
                self._enter(MissionPhase.CORRIDOR, now_s)
            elif request.service == "land":
                self._enter(MissionPhase.LANDING, now_s)
            elif request.service == "return":
                if self.phase is not MissionPhase.RETURN:
                    self._enter(MissionPhase.RETURN, now_s)
                    self._attempts = 1  # this one; kept across the retries
                self._since_s = now_s
        elif self._attempts >= self.plan.max_request_attempts:
            self._enter(MissionPhase.FAILED, now_s, f"{request.service} refused: {message}")

    def update(self, now_s: float, controller_phase: str, odometry_fresh: bool,
               position: Vec3 | None = None) -> Request | None:
        """Advance on the controller's phase (and the vehicle's position, world frame, for
        the way back); returns the next request, if any."""
        if self._since_s is None:
            self._since_s = now_s
        self._record(position)
        previous, self._controller = self._controller, controller_phase
        if controller_phase == _FAILSAFE and previous != _FAILSAFE:
            self.failsafes += 1
        if self.phase.finished:
            return None
        elapsed = now_s - self._since_s
        if self.phase is MissionPhase.PREFLIGHT:
            if controller_phase == _DISARMED and odometry_fresh:
                self._enter(MissionPhase.ARMING, now_s)
            elif elapsed > self.plan.ready_timeout_s:
                self._enter(MissionPhase.FAILED, now_s, "no fresh odometry / controller")
            return None
        if self.phase is MissionPhase.TAKEOFF and self._seen_flying and \
                controller_phase == _DISARMED and previous == "takeoff":
            return self._takeoff_aborted(now_s)
        if self._seen_flying and controller_phase == _DISARMED and \
                self.phase is not MissionPhase.LANDING:
            self._enter(MissionPhase.FAILED, now_s, "the vehicle disarmed during the mission"
                        + (" after a failsafe" if self.failsafes else ""))
            return None
        if elapsed > self.plan.step_timeout_s:
            self._enter(MissionPhase.FAILED, now_s, f"{self.phase.value} timed out")
            return self._request("land", now_s) if self._seen_flying else None
        if self.phase is MissionPhase.ARMING:
            return self._request("arm", now_s)
        if self.phase is MissionPhase.TAKEOFF:
            if not self._seen_flying:
                return self._request("takeoff", now_s)
            if controller_phase == _HOVER:
                self._enter(MissionPhase.HOVER_START, now_s)
            return None
        if self.phase is MissionPhase.HOVER_START:
            if elapsed >= self.plan.hover_start_s and controller_phase == _HOVER:
                return self._request("follow_corridor", now_s)
            return None
        if self.phase is MissionPhase.CORRIDOR:
            if controller_phase == _HOVER and previous == "corridor":
                self._enter(MissionPhase.HOVER_END, now_s)
            elif controller_phase == _HOVER and previous == _FAILSAFE:
                return self._request("follow_corridor", now_s)  # recovered: carry on along it
            return None
        if self.phase is MissionPhase.HOVER_END:
            if elapsed >= self.plan.hover_end_s and controller_phase == _HOVER:
                if self._another_pass(now_s):
                    return self._request("return", now_s, self._way_back())
                return self._request("land", now_s)
            return None
        if self.phase is MissionPhase.RETURN:
            return self._returning(now_s, controller_phase, previous, elapsed)
        if self.phase is MissionPhase.LANDING and controller_phase == _DISARMED:
            self._enter(MissionPhase.DONE, now_s)
        return None

    def _takeoff_aborted(self, now_s: float) -> None:
        """The controller gave up a takeoff that never left the ground: arm and take off
        again (the flight controller arms only at low throttle, which disarming gives it),
        up to `max_request_attempts` takeoffs."""
        self.takeoff_aborts += 1
        self._seen_flying = False
        if self.takeoff_aborts >= self.plan.max_request_attempts:
            self._enter(MissionPhase.FAILED, now_s, f"takeoff failed {self.takeoff_aborts} "
                        "times: the vehicle did not leave the ground")
        else:
            self._enter(MissionPhase.ARMING, now_s, "takeoff aborted: arming again")

    def _another_pass(self, now_s: float) -> bool:
        repeat = self.plan.repeat_until_s
        return repeat > 0 and self._takeoff_s is not None and \
            now_s - self._takeoff_s < repeat and bool(self._way_back())

    def _returning(self, now_s: float, controller_phase: str, previous: str,
                   elapsed: float) -> Request | None:
        """Back along the track: the controller flies it as waypoints, then hovers."""
        if controller_phase == "waypoints":
            self._seen_waypoints = True
            return None
        if controller_phase != _HOVER:
            return None
        lost = not self._seen_waypoints and elapsed > 3 * self.plan.retry_interval_s
        if previous == _FAILSAFE or lost:  # interrupted, or the path never arrived: again
            if self._attempts >= self.plan.max_request_attempts:
                self._enter(MissionPhase.FAILED, now_s, "the way back was not flown")
                return None
            self._seen_waypoints = False
            return self._request("return", now_s, self._way_back())
        if self._seen_waypoints:
            self.passes += 1
            self._track = []
            self._enter(MissionPhase.HOVER_START, now_s)
        return None
