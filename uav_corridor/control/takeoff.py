"""The takeoff's guards: when the climb may start, and whether it left the ground.

- The climb starts `arm_settle_s` after the arm (flight controllers arm only at low
  throttle). With a radio link that reports the vehicle's arming (MAVLink: `VehicleArming`
  other than NO_FEEDBACK), it starts only once an ARMED report arrived after the arm
  (finding R4); a REFUSED report, or none within `arm_confirm_timeout_s` of the arm, aborts
  the takeoff.
- A vehicle still on the floor `takeoff_check_s` into the climb was never armed by its
  flight controller (a lost ARM, a receiver failsafe on the ground): the takeoff is aborted
  rather than flying the rest of the mission on the reference's time with the vehicle on
  the floor.
- A DISARMED report after an ARMED one: the vehicle disarmed by itself (the not-flying
  check, finding R5).
"""

from __future__ import annotations

import math

from uav_corridor.control.arming import VehicleArming
from uav_corridor.control.config import MissionConfig
from uav_corridor.control.phases import Phase, TickReason
from uav_corridor.control.reference import Reference


class TakeoffGuard:
    def __init__(self, mission: MissionConfig) -> None:
        self.mission = mission
        self.aborts = 0
        self.start_s = -math.inf  # when the climb starts (inf: waiting for the vehicle)
        self.from_z_m = 0.0
        self.need_m = 0.0  # climb required by the takeoff check
        self._armed_at_s = -math.inf
        self._planned_s = -math.inf
        self._confirmed = False
        self._report: VehicleArming | None = None
        self._report_s = -math.inf
        self._armed_seen_s: float | None = None

    def report(self, report: VehicleArming, now_s: float) -> None:
        self._report, self._report_s = report, now_s
        if report is VehicleArming.ARMED and now_s >= self._armed_at_s:
            self._armed_seen_s = now_s

    @property
    def vehicle_reports(self) -> bool:
        """The link tells whether the vehicle is armed."""
        return self._report is not None and self._report is not VehicleArming.NO_FEEDBACK

    def armed(self, now_s: float) -> None:
        """The controller armed at `now_s`."""
        self._armed_at_s = now_s
        self._confirmed = False
        self._armed_seen_s = None

    def planned_start_s(self, now_s: float) -> float:
        return max(now_s, self._armed_at_s + self.mission.arm_settle_s)

    def climb_from(self, at_s: float, z_m: float, reference: Reference) -> None:
        """The takeoff reference starts at `at_s` from height `z_m`."""
        m = self.mission
        self._planned_s = at_s
        self.start_s = at_s if self._confirmed or not self.vehicle_reports else math.inf
        self.from_z_m = z_m
        climb = reference.sample(at_s + m.takeoff_check_s).position_m[2] - z_m
        self.need_m = min(m.takeoff_min_climb_m, 0.5 * climb)

    def confirmation(self, now_s: float) -> TickReason | None:
        """On the ground in a takeoff: None (wait for `start_s`), WAITING_FOR_ARMED,
        ARM_NOT_CONFIRMED (abort) or FLYING (confirmed late: start the climb now)."""
        if self._confirmed or not self.vehicle_reports:
            self._confirmed = True
            return None
        if self._armed_seen_s is not None:
            self._confirmed = True
            if self._planned_s < now_s:
                return TickReason.FLYING
            self.start_s = self._planned_s
            return None
        refused = self._report is VehicleArming.REFUSED and self._report_s >= self._armed_at_s
        if refused or now_s - self._armed_at_s > self.mission.arm_confirm_timeout_s:
            return TickReason.ARM_NOT_CONFIRMED
        return TickReason.WAITING_FOR_ARMED

    def failed(self, now_s: float, phase: Phase, z_m: float) -> bool:
        """Still on the ground `takeoff_check_s` into the climb."""
        if phase is not Phase.TAKEOFF or now_s < self.start_s + self.mission.takeoff_check_s:
            return False
        return z_m - self.from_z_m < self.need_m

    def vehicle_disarmed(self) -> bool:
        """The link reported the vehicle disarmed after it had reported it armed."""
        return self._armed_seen_s is not None and self._report is VehicleArming.DISARMED \
            and self._report_s > self._armed_seen_s
