"""The expected outcome of each fault scenario, checked on the recorded flight.

The checks shared by the scenarios are in `tools.flights.checks` (re-exported here), those
of the safety findings R4, R5, R8 and R10 in `tools.flights.safety_checks`; this module
has the failsafes that end on the floor and each scenario's list of checks. Times are sim
time.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from uav_corridor.tools.flights.checks import (  # noqa: F401 (the checks' one import place)
    FAILSAFE_MARGIN_S,
    FLIGHT_PHASES,
    LEVEL_RAD,
    Check,
    acceptance,
    camera_fault,
    collisions,
    commands_between,
    corruption_counted,
    count_between,
    dropout_rides_through,
    failsafe_spans,
    floor_contacts,
    floor_z,
    fmt_s,
    largest_gap_s,
    mission_ends,
    no_collision,
    no_floor_contact_in_flight,
    no_other_failsafe,
    node_restarted,
    random_loss,
    rides_out_restart,
    sim_samples,
    speed_at,
    tilt_max_rad,
    vision_back_before,
)
from uav_corridor.tools.flights.evidence import FlightEvidence
from uav_corridor.tools.flights.faults import FaultFlightRecord
from uav_corridor.tools.flights.safety_checks import (
    arming_confirmed,
    camera_frozen,
    completed_or_landed_safely,
    controller_resumed,
    never_disarmed_in_the_air,
    not_flying_stop,
    radio_restart,
    vision_lost_failsafe,
)

# --- failsafes that end on the floor -----------------------------------------------------------

def controller_failsafe(rec: FaultFlightRecord, ev: FlightEvidence, t0_s: float,
                        t1_s: float) -> list[Check]:
    """Mocap lost at t0: the observer predicts for max_gap_s (when its predictions are on),
    failsafe within the controller's timeout after that, level commands, hover thrust for
    hold_s, then the descent ratio of it; the vehicle descends."""
    th = rec.thresholds
    predicting = th.get("observer_predict_after_s", 0.0) > 0
    timeout = th.get("odometry_timeout_s", 0.1) + (th.get("observer_max_gap_s", 0.5)
                                                   if predicting else 0.0)
    hold = th.get("hold_s", 1.0)
    ratio = th.get("descent_thrust_ratio", 0.92)
    spans = failsafe_spans(ev, t0_s, t0_s + 1.0)
    if not spans:
        return [Check(f"failsafe after the mocap dropout at {t0_s:.2f} s", False,
                      "no failsafe", f"failsafe within {timeout:g} s")]
    start, end, _before, after = spans[0]
    delay = start - t0_s
    end_cmd = min(end, t1_s)
    cmds = commands_between(ev, start + 0.02, end_cmd)
    level = float(np.abs(cmds[:, :3]).max()) if len(cmds) else math.nan
    held = commands_between(ev, start + 0.05, start + hold - 0.05)
    down = commands_between(ev, start + hold + 0.1, end_cmd)
    measured_ratio = float(np.median(down[:, 3]) / np.median(held[:, 3])) \
        if len(held) and len(down) else math.nan
    z = ev.log.truth_position
    z0, z1 = (float(v[2]) for v in z.at(np.array([start, end_cmd])))
    return [
        Check(f"failsafe {delay:.2f} s after the mocap dropout at {t0_s:.2f} s",
              delay <= timeout + FAILSAFE_MARGIN_S, f"{delay:.2f} s (until {end:.2f} s, "
              f"then {after or 'end of record'})",
              f"<= {'observer max_gap_s + ' if predicting else ''}odometry_timeout_s = "
              f"{timeout:g} s (+{FAILSAFE_MARGIN_S:g} s)"),
        Check("failsafe commands are level", level <= 1e-6,
              f"max |roll|, |pitch|, |yaw rate| {level:.2g}", "0"),
        Check("failsafe holds, then descends", abs(measured_ratio - ratio) <= 0.01
              and z1 < z0 - 0.2, f"thrust ratio {measured_ratio:.3f}; z {z0:.2f} -> "
              f"{z1:.2f} m", f"descent_thrust_ratio {ratio:g} after hold_s {hold:g} s; "
              "lower by > 0.2 m"),
    ]


def recovered_in_air(ev: FlightEvidence, t0_s: float, t1_s: float) -> Check:
    spans = failsafe_spans(ev, t0_s, t0_s + 1.0)
    after = spans[0][3] if spans else ""
    low = ev.truth_between(t0_s, t1_s + 2.0)
    z_min = float(low.values[:, 2].min()) - floor_z(ev) if len(low) else math.nan
    touched = floor_contacts(ev, t0_s, t1_s + 2.0)
    corridor_after = any(t > t1_s and p.startswith("corridor") for t, p in ev.mission_phases)
    ok = after in ("hover", "corridor") and not touched and corridor_after
    return Check("odometry back in the air: hover there, the mission carries on", ok,
                 f"controller -> {after or 'nothing'}; lowest {z_min:.2f} m above the floor; "
                 f"floor contacts {len(touched)}; mission into the corridor after: "
                 f"{corridor_after}", "hover, no floor contact, then the corridor")


def disarmed_on_floor(rec: FaultFlightRecord, ev: FlightEvidence, start_s: float,
                      after_s: float, who: str) -> Check:
    """Ends disarmed on the floor: the controller (disarm_after_s after `start_s`) or the
    vehicle's receiver (on touchdown)."""
    z_end = float(ev.log.truth_position.values[-1, 2]) - floor_z(ev)
    armed = sim_samples(ev, ev.end_s - 1.5, ev.end_s, "armed")
    touchdowns = floor_contacts(ev, start_s, ev.end_s)
    impact = speed_at(ev, touchdowns[0]) if touchdowns else math.nan
    disarm_s = math.nan
    if who == "controller":
        disarm = [t for t, p in ev.controller_phases if p == "disarmed" and t > start_s]
        disarm_s = disarm[0] - start_s if disarm else math.nan
        timely = abs(disarm_s - after_s) <= 0.3
    else:
        timely = bool(touchdowns)
    ok = z_end <= 0.05 and armed and armed[-1] == 0.0 and timely
    when = f"disarmed {disarm_s:.2f} s after the failsafe began; " if who == "controller" \
        else ""
    return Check(f"{who} failsafe ends disarmed on the floor", ok,
                 f"{when}height at the end {z_end:.3f} m; sim armed at the end "
                 f"{armed[-1:] or 'unknown'}; touchdown at {impact:.2f} m/s",
                 (f"disarmed {after_s:g} s after the failsafe began" if who == "controller"
                  else "disarmed on touchdown") + ", on the floor")


def receiver_failsafe(rec: FaultFlightRecord, ev: FlightEvidence, t0_s: float, t1_s: float
                      ) -> list[Check]:
    th = rec.thresholds
    timeout = th.get("fc_failsafe_timeout_s", 0.2)
    failsafes = ev.figure_change("sim_node", "failsafes", t0_s, t1_s)
    warned = [s.t_s for s in ev.samples("sim_node") if t0_s <= s.t_s <= t1_s
              and s.message == "radio failsafe"]
    touchdown = floor_contacts(ev, t0_s, t1_s)
    t_down = touchdown[0] if touchdown else t1_s
    tilt = tilt_max_rad(ev, t0_s + timeout + 0.1, t_down - 0.05)
    z = ev.log.truth_position.at(np.array([t0_s, t_down]))[:, 2]
    frames = "mavlink commands" if rec.radio == "mavlink" else "dsm2 commands"
    back = ev.figure_change("sim_node", frames, t1_s, ev.end_s)
    armed_after = sim_samples(ev, t1_s + 0.5, ev.end_s, "armed")
    return [
        Check("the vehicle's receiver failsafe", failsafes >= 1 and bool(warned),
              f"failsafes +{failsafes:.0f}, 'radio failsafe' reported at "
              f"{', '.join(fmt_s(t) for t in warned[:2]) or 'never'}",
              f"after fc.failsafe_timeout_s = {timeout:g} s without a valid frame"),
        Check("level descent to the floor", tilt <= LEVEL_RAD and bool(touchdown)
              and z[1] < z[0] - 0.5, f"max tilt {math.degrees(tilt):.1f} deg; z "
              f"{z[0]:.2f} -> {z[1]:.2f} m; touchdown at "
              f"{fmt_s(t_down) if touchdown else 'none'}",
              f"tilt <= {math.degrees(LEVEL_RAD):g} deg, down to the floor"),
        Check("stays disarmed when the link returns", back > 0 and bool(armed_after)
              and max(armed_after) == 0.0, f"{frames} after the link returned +{back:.0f}; "
              f"armed {sorted(set(armed_after))}",
              "frames arrive again, the vehicle stays disarmed (arming needs low throttle)"),
    ]


# --- the scenarios ----------------------------------------------------------------------------

def _ride_through(rec: FaultFlightRecord, ev: FlightEvidence) -> list[Check]:
    checks = [mission_ends(ev, "done"), no_collision(ev), no_floor_contact_in_flight(ev),
              *acceptance(ev)]
    for link, directions in (("vicon", ("forward",)),
                             (rec.radio or "dsm2", ("forward", "reply")
                              if rec.radio == "mavlink" else ("forward",))):
        for direction in directions:
            checks.append(random_loss(rec, link, direction, 0.2))
    hold = rec.thresholds.get("hold_s", 1.0)
    dropouts = rec.windows("vicon", "blackout")
    for t0, t1 in dropouts:
        checks.append(dropout_rides_through(rec, ev, t0, t1))
    checks.append(no_other_failsafe(ev, [(t0, t1 + hold) for t0, t1 in dropouts]))
    for kind in ("freeze", "black", "blank"):
        for t0, t1 in rec.windows("camera", kind):
            checks.append(camera_fault(rec, ev, kind, t0, t1))
    for kill in sorted({k["node"] for k in rec.kills}):
        checks += [node_restarted(rec, ev, kill), vision_back_before(rec, ev, kill)]
    return checks


def _mocap_lost(rec: FaultFlightRecord, ev: FlightEvidence) -> list[Check]:
    checks = [no_collision(ev), never_disarmed_in_the_air(ev)]
    for kill in sorted({k["node"] for k in rec.kills}):
        checks += [node_restarted(rec, ev, kill), rides_out_restart(rec, ev, kill)]
    windows = sorted(rec.windows("vicon", "blackout"))
    for t0, t1 in windows:
        checks += controller_failsafe(rec, ev, t0, t1)
        if math.isfinite(t1):
            checks.append(recovered_in_air(ev, t0, t1))
        else:
            spans = failsafe_spans(ev, t0, t0 + 1.0)
            start = spans[0][0] if spans else t0
            checks.append(disarmed_on_floor(rec, ev, start,
                                            rec.thresholds.get("disarm_after_s", 8.0),
                                            "controller"))
    checks.append(mission_ends(ev, "failed"))
    return checks


def _radio_lost(rec: FaultFlightRecord, ev: FlightEvidence) -> list[Check]:
    checks = [no_collision(ev), never_disarmed_in_the_air(ev)]
    for kind in ("corrupt", "truncate"):
        for t0, t1 in rec.windows("radio", kind):
            checks.append(corruption_counted(rec, ev, kind, t0, t1))
    for t0, t1 in rec.windows("radio", "blackout"):
        checks += receiver_failsafe(rec, ev, t0, t1)
        checks.append(disarmed_on_floor(rec, ev, t0, 0.0, "receiver"))
        checks.append(not_flying_stop(rec, ev, t0))
    return checks


def _restarts(rec: FaultFlightRecord, ev: FlightEvidence) -> list[Check]:
    checks = [no_collision(ev), never_disarmed_in_the_air(ev), completed_or_landed_safely(ev)]
    kills = {k["node"] for k in rec.kills}
    if "position_controller" in kills:
        checks += [node_restarted(rec, ev, "position_controller"),
                   controller_resumed(rec, ev)]
    if "radio_bridge" in kills:
        checks += [node_restarted(rec, ev, "radio_bridge"), radio_restart(rec, ev)]
    if not kills:
        checks.append(Check("nodes killed", False, "none", "position_controller, "
                            "radio_bridge"))
    return checks


def _arming_refused(rec: FaultFlightRecord, ev: FlightEvidence) -> list[Check]:
    checks = [mission_ends(ev, "done"), no_collision(ev), no_floor_contact_in_flight(ev),
              never_disarmed_in_the_air(ev), arming_confirmed(rec, ev)]
    link = rec.radio or "mavlink"
    for direction in ("forward", "reply"):
        checks.append(random_loss(rec, link, direction, 0.2))
    return checks


def _camera_frozen(rec: FaultFlightRecord, ev: FlightEvidence) -> list[Check]:
    checks = [mission_ends(ev, "done"), no_collision(ev), no_floor_contact_in_flight(ev),
              *acceptance(ev)]
    windows = rec.windows("camera", "repeat")
    checks += [camera_frozen(rec, ev, t0, t1) for t0, t1 in windows]
    if not windows:
        checks.append(Check("camera frozen", False, "no repeat fault applied", "one"))
    return checks


def _vision_lost(rec: FaultFlightRecord, ev: FlightEvidence) -> list[Check]:
    checks = [no_collision(ev), never_disarmed_in_the_air(ev)]
    windows = sorted(rec.windows("camera", "black"))
    if not windows:
        return [*checks, Check("camera lost", False, "no black fault applied", "one")]
    t0 = windows[0][0]
    checks += vision_lost_failsafe(rec, ev, t0)
    starts = [t for t, p in ev.controller_phases if p == "failsafe" and t >= t0]
    checks.append(disarmed_on_floor(rec, ev, starts[0] if starts else t0,
                                    rec.thresholds.get("disarm_after_s", 8.0), "controller"))
    checks.append(mission_ends(ev, "failed"))
    return checks


EVALUATIONS: dict[str, Callable[[FaultFlightRecord, FlightEvidence], list[Check]]] = {
    "ride_through": _ride_through, "mocap_lost": _mocap_lost, "radio_lost": _radio_lost,
    "restarts": _restarts, "arming_refused": _arming_refused,
    "camera_frozen": _camera_frozen, "vision_lost": _vision_lost}


def evaluate(rec: FaultFlightRecord, ev: FlightEvidence) -> list[Check]:
    """The scenario's checks (a script without a built-in scenario gets the common ones)."""
    judge = EVALUATIONS.get(rec.scenario)
    if judge is None:
        return [no_collision(ev), no_floor_contact_in_flight(ev),
                never_disarmed_in_the_air(ev)]
    return judge(rec, ev)
