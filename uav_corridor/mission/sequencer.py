"""The corridor mission as a state machine over the position controller's phases.

arm -> take off to the corridor's mid-height in the MOCA room -> hover -> fly along the
corridor holding its centre line -> hover at the end -> land. With `repeat_until_s` (the
endurance soak) the vehicle instead flies back along its own track to where the first hover
was, hovers and flies the corridor again, until the mission has run that long since the
takeoff; then it lands. With `fly_back` (the vision-only flight, issue 15) the end hover is
followed by the corridor flown back (a second follow_corridor: the controller's plan
reverses to where it started, in the room) and a hover there, then the landing. The
sequencer only decides; the mission node calls the controller's
services (or, for the way back, publishes the path) and feeds back replies and phases.
Mission phases (published for the report): preflight, arming, takeoff, hover_start,
corridor, hover_end, return, corridor_back, hover_back, landing, done, failed.

The controller's phase changes come in as events (`observe_controller`, every message, so
that none is missed between two updates): a failsafe or a restart of the controller
(`starting`, finding R10: it comes back hovering where the vehicle is) interrupts what the
controller flew, and the mission asks for it again (the corridor from where the vehicle is,
the way back, the landing). `not_flying` (finding R5: the vehicle did not fly as commanded;
the controller brings it down and disarms) fails the mission, or with
`rearm_when_not_flying` arms and flies it again once the controller is disarmed.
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
    CORRIDOR_BACK = "corridor_back"
    HOVER_BACK = "hover_back"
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
    fly_back: bool = param(False, "after the end hover, fly the corridor back to the room "
                           "(the controller's corridor plan reversed) and hover there "
                           "hover_start_s before landing")
    rearm_when_not_flying: int = param(
        0, "times the mission arms and takes off again after the controller stopped a vehicle "
        "that did not fly as commanded (0: the mission fails; the operator may arm by hand)",
        min=0, max=10)


class MissionFailure(enum.Enum):
    """Why a mission failed (the text follows "failed: " on mission/phase)."""

    NOT_READY = "no fresh odometry / controller"
    REFUSED = "refused"  # "<service> refused: <reply>"
    DISARMED = "the vehicle disarmed during the mission"
    DISARMED_AFTER_FAILSAFE = "the vehicle disarmed during the mission after a failsafe"
    TIMED_OUT = "timed out"  # "<phase> timed out"
    TAKEOFF_FAILED = "the vehicle did not leave the ground"  # "takeoff failed n times: ..."
    WAY_BACK = "the way back was not flown"
    NOT_FLYING = "the vehicle did not fly as commanded"


Vec3 = tuple[float, float, float]
#: the way back retraces the corridor track through points this far apart
RETRACE_SPACING_M = 0.5


@dataclass(frozen=True)
class Request:
    """A controller service to call: 'arm', 'takeoff', 'follow_corridor' or 'land'; or
    'return': a path (world frame) to publish to the controller."""

    service: str
    waypoints: tuple[Vec3, ...] = ()


# controller phases (uav_corridor.control.phases.Phase values)
_HOVER, _DISARMED, _FAILSAFE = "hover", "disarmed", "failsafe"
_STARTING, _NOT_FLYING, _TAKEOFF = "starting", "not_flying", "takeoff"
_INTERRUPTIONS = (_FAILSAFE, _STARTING)


class MissionSequencer:
    def __init__(self, plan: MissionPlan | None = None) -> None:
        self.plan = plan or MissionPlan()
        self.phase = MissionPhase.PREFLIGHT
        self.reason = ""
        self.failure: MissionFailure | None = None
        self.failsafes = 0
        self.takeoff_aborts = 0
        self.controller_restarts = 0
        self.not_flying_stops = 0
        self.rearms = 0
        self._stopped = False  # not_flying seen: the controller stopped the flight
        self._interrupted = False  # a failsafe or restart since the controller last flew
        self._seen: set[str] = set()  # controller phases seen since the last request
        self._aborted_takeoff = False  # takeoff -> disarmed seen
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

    def _enter(self, phase: MissionPhase, now_s: float, reason: str = "") -> None:
        self.phase = phase
        self._since_s = now_s
        self._attempts = 0
        if reason:
            self.reason = reason

    def _fail(self, failure: MissionFailure, now_s: float, text: str = "") -> None:
        self.failure = failure
        self._enter(MissionPhase.FAILED, now_s, text or failure.value)

    def observe_controller(self, phase: str) -> None:
        """A controller phase message (every one, in order)."""
        previous, self._controller = self._controller, phase
        if phase == previous:
            return
        self._seen.add(phase)
        if phase == _FAILSAFE:
            self.failsafes += 1
        if phase == _STARTING and previous:
            self.controller_restarts += 1
        if phase in _INTERRUPTIONS:
            self._interrupted = True
        elif phase in ("corridor", "waypoints", "landing"):
            self._interrupted = False  # flying what was asked again
        if phase == _NOT_FLYING:
            self.not_flying_stops += 1
            self._stopped = True
        self._aborted_takeoff = self._aborted_takeoff or \
            (previous == _TAKEOFF and phase == _DISARMED)

    def _request(self, service: str, now_s: float,
                 waypoints: tuple[Vec3, ...] = ()) -> Request | None:
        if self._pending is not None or now_s < self._retry_at_s:
            return None
        self._attempts += 1
        self._pending = Request(service, waypoints)
        self._seen.clear()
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
            elif request.service == "follow_corridor_back":
                self._enter(MissionPhase.CORRIDOR_BACK, now_s)
            elif request.service == "land":
                self._enter(MissionPhase.LANDING, now_s)
            elif request.service == "return":
                if self.phase is not MissionPhase.RETURN:
                    self._enter(MissionPhase.RETURN, now_s)
                    self._attempts = 1  # this one; kept across the retries
                self._since_s = now_s
        elif self._attempts >= self.plan.max_request_attempts:
            self._fail(MissionFailure.REFUSED, now_s, f"{request.service} refused: {message}")

    def update(self, now_s: float, controller_phase: str, odometry_fresh: bool,
               position: Vec3 | None = None) -> Request | None:
        """Advance on the controller's phase (and the vehicle's position, world frame, for
        the way back); returns the next request, if any."""
        if self._since_s is None:
            self._since_s = now_s
        self._record(position)
        self.observe_controller(controller_phase)
        if self.phase.finished:
            return None
        elapsed = now_s - self._since_s
        if self.phase is MissionPhase.PREFLIGHT:
            if controller_phase == _DISARMED and odometry_fresh:
                self._enter(MissionPhase.ARMING, now_s)
            elif elapsed > self.plan.ready_timeout_s:
                self._fail(MissionFailure.NOT_READY, now_s)
            return None
        if self._seen_flying and self._stopped:
            return self._not_flying(now_s, controller_phase)
        if self.phase is MissionPhase.TAKEOFF and self._seen_flying and \
                controller_phase == _DISARMED and self._aborted_takeoff:
            return self._takeoff_aborted(now_s)
        if self._seen_flying and controller_phase == _DISARMED and \
                self.phase is not MissionPhase.LANDING:
            self._fail(MissionFailure.DISARMED_AFTER_FAILSAFE if self.failsafes
                       else MissionFailure.DISARMED, now_s)
            return None
        if elapsed > self.plan.step_timeout_s:
            self._fail(MissionFailure.TIMED_OUT, now_s, f"{self.phase.value} timed out")
            return self._request("land", now_s) if self._seen_flying else None
        return self._step(now_s, controller_phase, elapsed)

    def _step(self, now_s: float, controller_phase: str, elapsed: float) -> Request | None:
        """The mission phase's own work, on the controller's current phase."""
        hovering = controller_phase == _HOVER
        if self.phase is MissionPhase.ARMING:
            return self._request("arm", now_s)
        if self.phase is MissionPhase.TAKEOFF:
            if not self._seen_flying:
                return self._request("takeoff", now_s)
            if hovering:
                self._enter(MissionPhase.HOVER_START, now_s)
            return None
        if self.phase is MissionPhase.HOVER_START:
            if elapsed >= self.plan.hover_start_s and hovering:
                return self._request("follow_corridor", now_s)
            return None
        if self.phase is MissionPhase.CORRIDOR:
            if hovering and self._interrupted:  # a failsafe or a restart: carry on along it
                return self._request("follow_corridor", now_s)
            if hovering and "corridor" in self._seen:
                self._enter(MissionPhase.HOVER_END, now_s)
            return None
        if self.phase is MissionPhase.CORRIDOR_BACK:
            if hovering and self._interrupted:  # carry on back
                return self._request("follow_corridor_back", now_s)
            if hovering and "corridor" in self._seen:
                self._enter(MissionPhase.HOVER_BACK, now_s)
            return None
        if self.phase is MissionPhase.HOVER_BACK:
            if elapsed >= self.plan.hover_start_s and hovering:
                return self._request("land", now_s)
            return None
        if self.phase is MissionPhase.HOVER_END:
            if elapsed >= self.plan.hover_end_s and hovering:
                if self.plan.fly_back:
                    return self._request("follow_corridor_back", now_s)
                if self._another_pass(now_s):
                    return self._request("return", now_s, self._way_back())
                return self._request("land", now_s)
            return None
        if self.phase is MissionPhase.RETURN:
            return self._returning(now_s, controller_phase, elapsed)
        if self.phase is MissionPhase.LANDING:
            if controller_phase == _DISARMED:
                self._enter(MissionPhase.DONE, now_s)
            elif hovering and self._interrupted:  # the controller restarted in the air
                return self._request("land", now_s)
        return None

    def _not_flying(self, now_s: float, controller_phase: str) -> Request | None:
        """The controller stopped a vehicle that did not fly as commanded (it brings it
        down and disarms): the mission fails, or by its policy arms and flies again."""
        if self.rearms >= self.plan.rearm_when_not_flying:
            self._fail(MissionFailure.NOT_FLYING, now_s)
            return None
        if controller_phase == _DISARMED:
            self.rearms += 1
            self._stopped = False
            self._seen_flying = False
            self._enter(MissionPhase.ARMING, now_s, f"{MissionFailure.NOT_FLYING.value}: "
                        f"arming again ({self.rearms} of {self.plan.rearm_when_not_flying})")
        return None

    def _takeoff_aborted(self, now_s: float) -> None:
        """The controller gave up a takeoff that never left the ground: arm and take off
        again (the flight controller arms only at low throttle, which disarming gives it),
        up to `max_request_attempts` takeoffs."""
        self.takeoff_aborts += 1
        self._seen_flying = False
        self._aborted_takeoff = False
        if self.takeoff_aborts >= self.plan.max_request_attempts:
            self._fail(MissionFailure.TAKEOFF_FAILED, now_s, f"takeoff failed "
                       f"{self.takeoff_aborts} times: {MissionFailure.TAKEOFF_FAILED.value}")
        else:
            self._enter(MissionPhase.ARMING, now_s, "takeoff aborted: arming again")

    def _another_pass(self, now_s: float) -> bool:
        repeat = self.plan.repeat_until_s
        return repeat > 0 and self._takeoff_s is not None and \
            now_s - self._takeoff_s < repeat and bool(self._way_back())

    def _returning(self, now_s: float, controller_phase: str, elapsed: float
                   ) -> Request | None:
        """Back along the track: the controller flies it as waypoints, then hovers."""
        if controller_phase != _HOVER:
            return None
        flown = "waypoints" in self._seen
        lost = not flown and elapsed > 3 * self.plan.retry_interval_s
        if self._interrupted or lost:  # interrupted, or the path never arrived: again
            if self._attempts >= self.plan.max_request_attempts:
                self._fail(MissionFailure.WAY_BACK, now_s)
                return None
            return self._request("return", now_s, self._way_back())
        if flown:
            self.passes += 1
            self._track = []
            self._enter(MissionPhase.HOVER_START, now_s)
        return None
