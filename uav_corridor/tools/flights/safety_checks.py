"""Checks of the safety findings on recorded fault flights: R10 (nodes restarted in
flight), R5 (commanded to fly, not flying), R4 (arming confirmed before the climb) and R8
(a frozen camera). Each says what it measured against what was expected; times are sim
time (docs/reliability.md has the thresholds and the measured figures).
"""

from __future__ import annotations

import math

import numpy as np

from uav_corridor.common.constants import GRAVITY_M_S2
from uav_corridor.control.phases import Phase
from uav_corridor.mission.sequencer import MissionFailure
from uav_corridor.ros.vision_scaffold import failure_counter
from uav_corridor.tools.flights.checks import (
    FRAME_LATENCY_S,
    VISION_RESUME_S,
    Check,
    count_between,
    floor_z,
    sim_samples,
)
from uav_corridor.tools.flights.evidence import FlightEvidence
from uav_corridor.tools.flights.faults import FaultFlightRecord
from uav_corridor.util.health import counter_key
from uav_corridor.vision.types import FailureReason

#: a disarm above this height is a disarm in the air (issue 17: never above 0.1 m)
DISARM_MAX_HEIGHT_M = 0.1
#: the vehicle falls freely (motors off) below this vertical acceleration (up), for this long
FREE_FALL_ACCEL_M_S2 = -0.7 * GRAVITY_M_S2
FREE_FALL_MIN_S = 0.05
#: R5: not flying noticed at most this long after the vehicle stopped obeying (beyond the
#: check's own window and confirmation time: the kernel weighs the newest samples little)
NOT_FLYING_MARGIN_S = 1.0
#: R10: the restarted controller's hover point is where the vehicle was, within
RESUME_POINT_M = 0.15
#: idle thrust and below: on the ground; a climb command is above this
CLIMB_THRUST = 0.15
#: issue 15, vision lost with no mocap: the failsafe begins at most this long after its
#: bound (node scheduling, a camera frame's period)
VISION_LOST_MARGIN_S = 0.15
#: ... the vehicle is stopped at the end of the braking hold below this true speed
VISION_LOST_STOPPED_M_S = 0.1
#: ... and lands within this horizontal distance of where the failsafe began
VISION_LOST_DRIFT_M = 0.5


def _height(ev: FlightEvidence, t_s: float) -> float:
    return float(ev.log.truth_position.at(np.array([t_s]))[0, 2]) - floor_z(ev)


def free_falls(ev: FlightEvidence) -> list[tuple[float, float]]:
    """(start, height above the floor at the start) of every free fall (motors off in the
    air): the true vertical acceleration below FREE_FALL_ACCEL_M_S2 for FREE_FALL_MIN_S."""
    v = ev.log.truth_velocity
    if len(v) < 3:
        return []
    az = np.gradient(v.values[:, 2], v.t_s)
    falling = az < FREE_FALL_ACCEL_M_S2
    out, start = [], None
    for t, fall in zip(v.t_s, falling, strict=True):
        if fall and start is None:
            start = float(t)
        elif not fall and start is not None:
            if t - start >= FREE_FALL_MIN_S:
                out.append((start, _height(ev, start)))
            start = None
    return out


def disarms(ev: FlightEvidence) -> list[tuple[float, float]]:
    """(time, height above the floor) of every disarm of the vehicle: its flight controller
    going from armed to disarmed in sim_node's /diagnostics (1 Hz); the height is where a
    free fall began in between (a disarm in the air), else where it was when seen
    disarmed (on the floor)."""
    out, armed_at = [], None
    falls = free_falls(ev)
    for sample in ev.samples("sim_node"):
        armed = sample.number("armed")
        if armed == 1.0:
            armed_at = sample.t_s
        elif armed == 0.0 and armed_at is not None:
            falling = [f for f in falls if armed_at - 0.2 <= f[0] <= sample.t_s]
            out.append(falling[0] if falling else (sample.t_s, _height(ev, sample.t_s)))
            armed_at = None
    return out


def never_disarmed_in_the_air(ev: FlightEvidence) -> Check:
    events = disarms(ev)
    falls = [f for f in free_falls(ev) if f[1] > DISARM_MAX_HEIGHT_M]
    worst = max((h for _t, h in events), default=math.nan)
    ok = not falls and all(h <= DISARM_MAX_HEIGHT_M for _t, h in events)
    text = ", ".join(f"{t:.2f} s at {h:.3f} m" for t, h in events) or "no disarm"
    return Check("never a disarm in the air", ok,
                 f"disarms: {text} (highest {worst:.3f} m); free falls from above "
                 f"{DISARM_MAX_HEIGHT_M:g} m: {len(falls)}",
                 f"every disarm at or below {DISARM_MAX_HEIGHT_M:g} m above the floor, no "
                 "free fall")


def _kill_time(rec: FaultFlightRecord, node: str) -> float:
    return min((k["t_s"] for k in rec.kills if k["node"] == node), default=math.inf)


def controller_resumed(rec: FaultFlightRecord, ev: FlightEvidence) -> Check:
    """R10: the restarted controller commanded nothing until fresh odometry, then hovered
    where the vehicle was (never disarmed), reported it, and the mission flew on."""
    t_kill = _kill_time(rec, "position_controller")
    after = [(t, p) for t, p in ev.controller_phases if t > t_kill]
    names = [p for _t, p in after]
    starting = names.index(Phase.STARTING.value) if Phase.STARTING.value in names else -1
    hover_t = next((t for t, p in after[starting + 1:] if p == Phase.HOVER.value), math.inf) \
        if starting >= 0 else math.inf
    resumed_phase = names[starting + 1] if 0 <= starting < len(names) - 1 else "none"
    cmds = ev.log.commands.between(t_kill, hover_t + 0.5)
    disarm_cmds = int(np.count_nonzero(cmds.values[:, 4] < 0.5)) if len(cmds) else 0
    setpoint = ev.log.setpoint_position.between(hover_t, hover_t + 0.2)
    truth = ev.log.truth_position.at(np.array([hover_t]))[0]
    offset = float(np.linalg.norm(setpoint.values[0] - truth)) if len(setpoint) else math.inf
    corridor_t = next((t for t, p in after if p == "corridor" and t > hover_t), math.inf)
    reported = ev.figure_change("position_controller", counter_key("resumed in flight"),
                                t_kill, ev.end_s)
    ok = resumed_phase == Phase.HOVER.value and disarm_cmds == 0 and \
        offset <= RESUME_POINT_M and reported >= 1 and math.isfinite(corridor_t)
    return Check(
        f"position_controller restarted at {t_kill:.2f} s hovers where the vehicle is", ok,
        f"phases after the kill {names[:4]}; disarm commands {disarm_cmds}; hover point "
        f"{offset * 100:.1f} cm from the vehicle, {_height(ev, hover_t):.2f} m up; 'resumed "
        f"in flight' +{reported:.0f}; in hover {corridor_t - hover_t:.2f} s, then the "
        "corridor again",
        f"starting -> hover, no disarm command, hover point within {RESUME_POINT_M:g} m, "
        "reported, the corridor flown on")


def radio_restart(rec: FaultFlightRecord, ev: FlightEvidence) -> Check:
    """R10, radio side: the restarted radio_bridge sends nothing until its first command;
    the vehicle's receiver failsafe covers the silence when it is longer than
    fc.failsafe_timeout_s (in lockstep a restart may cost little sim time); frames come
    back; the flight goes on, or the controller stops it and it lands."""
    t_kill = _kill_time(rec, "radio_bridge")
    t_back = radio_back_s(ev, t_kill)
    reports = [x for x in ev.samples("radio_bridge") if x.t_s > t_kill]
    sending = next((x.t_s for x in reports if x.message == "sending commands"), math.inf)
    failsafes = ev.figure_change("sim_node", "failsafes", t_kill, min(t_back, sending) + 1.0)
    lowest = ev.truth_between(t_kill, min(t_back, ev.end_s) + 1.0)
    z_min = float(lowest.values[:, 2].min()) - floor_z(ev) if len(lowest) else math.nan
    stopped = [t for t, p in ev.controller_phases if p == Phase.NOT_FLYING.value
               and t > t_kill]
    outcome = f"the controller stopped the flight at {stopped[0]:.2f} s (not flying)" \
        if stopped else "the flight went on"
    timeout = rec.thresholds.get("fc_failsafe_timeout_s", 0.2)
    ok = math.isfinite(t_back) and math.isfinite(sending)
    return Check(
        f"radio_bridge restarted at {t_kill:.2f} s: the vehicle's own failsafe meanwhile", ok,
        f"sending again {sending - t_kill:.2f} s later (its reports), frames at the vehicle "
        f"by {t_back - t_kill:.2f} s; receiver failsafes +{failsafes:.0f}; lowest "
        f"{z_min:.2f} m above the floor; {outcome}",
        f"frames come back; a silence longer than fc.failsafe_timeout_s = {timeout:g} s is "
        "the receiver failsafe's")


def radio_back_s(ev: FlightEvidence, t_kill_s: float) -> float:
    """When radio commands reached the vehicle again after a radio_bridge kill: the first
    sim_node report whose count of received commands grew past the first report after the
    kill (which may still count frames from before it). An upper bound, to 1 s."""
    baseline = math.nan
    for sample in ev.samples("sim_node"):
        if sample.t_s <= t_kill_s:
            continue
        n = sample.number("dsm2 commands") + sample.number("mavlink commands")
        if not math.isfinite(baseline):
            baseline = n
        elif n > baseline:
            return sample.t_s
    return math.inf


def completed_or_landed_safely(ev: FlightEvidence) -> Check:
    """R10: the mission completes, or the vehicle ends disarmed on the floor after the
    controller stopped the flight (never a disarm in the air: a check of its own)."""
    final = ev.final_mission_phase or "none"
    z_end = float(ev.log.truth_position.values[-1, 2]) - floor_z(ev)
    armed = sim_samples(ev, ev.end_s - 1.5, ev.end_s, "armed")
    landed = z_end <= 0.05 and bool(armed) and armed[-1] == 0.0
    ok = final.startswith("done") or (final.startswith(
        f"failed: {MissionFailure.NOT_FLYING.value}") and landed)
    return Check("the mission completes, or the vehicle lands safely", ok,
                 f"mission {final!r}; at the end {z_end:.3f} m above the floor, disarmed "
                 f"{landed}", "done, or failed (not flying) and disarmed on the floor")


def not_flying_stop(rec: FaultFlightRecord, ev: FlightEvidence, t0_s: float) -> Check:
    """R5: the vehicle stops obeying at t0 (its receiver failsafe fc.failsafe_timeout_s
    after the link cut): the controller notices, stops commanding flight, and disarms; the
    mission fails saying so."""
    th = rec.thresholds
    obeys_until = t0_s + th.get("fc_failsafe_timeout_s", 0.2)
    bound = th.get("not_flying_window_s", 0.6) + th.get("not_flying_confirm_s", 0.1) + \
        NOT_FLYING_MARGIN_S
    stops = [t for t, p in ev.controller_phases if p == Phase.NOT_FLYING.value
             and t >= t0_s]
    t_stop = stops[0] if stops else math.inf
    disarmed = any(p == Phase.DISARMED.value and t > t_stop for t, p in ev.controller_phases)
    counted = ev.figure_change("position_controller", counter_key("not flying stops"), t0_s,
                               ev.end_s)
    final = ev.final_mission_phase or "none"
    failed = final.startswith(f"failed: {MissionFailure.NOT_FLYING.value}")
    delay = t_stop - obeys_until
    ok = delay <= bound and disarmed and counted >= 1 and failed
    return Check(
        "commanded to fly, not flying: noticed and stopped", ok,
        f"not_flying {delay:.2f} s after the vehicle stopped obeying ({t_stop - t0_s:.2f} s "
        f"after the cut); controller disarmed after: {disarmed}; counted +{counted:.0f}; "
        f"mission {final!r}",
        f"within not_flying window_s + confirm_s + {NOT_FLYING_MARGIN_S:g} s = {bound:g} s, "
        f"then disarmed, on /diagnostics, mission 'failed: "
        f"{MissionFailure.NOT_FLYING.value}'")


def arming_confirmed(rec: FaultFlightRecord, ev: FlightEvidence) -> Check:
    """R4: the vehicle refused the first arm requests; radio_bridge retried until its
    HEARTBEAT said armed; the controller climbed only after that; no takeoff abort."""
    refusals = rec.thresholds.get("fc_refuse_arm_requests", 0.0)
    refused = ev.figure("sim_node", "mavlink arm_refused")
    requests = ev.figure("sim_node", "mavlink arm_requests")
    retries = ev.figure("radio_bridge", "arm retries")
    armed_t = next((t for t, text in ev.arming_reports if text == "armed"), math.inf)
    asked_t = next((t for t, text in ev.arming_reports if text == "arming"), math.nan)
    cmds = ev.log.commands
    climbing = cmds.t_s[(cmds.values[:, 3] > CLIMB_THRUST) & (cmds.values[:, 4] > 0.5)] \
        if len(cmds) else np.zeros(0)
    climb_t = float(climbing[0]) if len(climbing) else math.inf
    aborts = ev.figure("position_controller", counter_key("takeoff aborts"))
    timeout = rec.thresholds.get("arming_timeout_s", 5.0)
    ok = refused == refusals and requests > refusals and retries >= refusals and \
        climb_t >= armed_t - 0.05 and not aborts > 0 and armed_t - asked_t <= timeout
    return Check(
        "arming confirmed before the climb", ok,
        f"arm requests {requests:.0f}, refused {refused:.0f}, retries {retries:.0f}; "
        f"'arming' at {asked_t:.2f} s, 'armed' {armed_t - asked_t:.2f} s later; climb "
        f"{climb_t - armed_t:+.2f} s after the armed report; takeoff aborts {aborts:.0f}",
        f"{refusals:.0f} refused, retried until armed within arming.timeout_s = "
        f"{timeout:g} s, the climb after the armed report, no abort")


def camera_frozen(rec: FaultFlightRecord, ev: FlightEvidence, t0_s: float, t1_s: float
                  ) -> Check:
    """R8: the picture stops changing at t0 while frames keep coming: the first
    frozen.max_unchanged_frames frames (over frozen.min_unchanged_s) are still processed,
    then the vision reports "frozen" and publishes nothing until the fault ends."""
    th = rec.thresholds
    frames_n = int(th.get("frozen_max_unchanged_frames", 10))
    min_s = th.get("frozen_min_unchanged_s", 0.5)
    images = count_between(ev.image_stamps, t0_s, t1_s)
    rate = images / (t1_s - t0_s) if t1_s > t0_s else math.nan
    bound = max(frames_n / rate, min_s) + 2.0 / rate + FRAME_LATENCY_S if rate > 0 \
        else math.nan
    outputs = ev.segment_stamps[(ev.segment_stamps > t0_s) & (ev.segment_stamps < t1_s)]
    detected = (float(outputs[-1]) if len(outputs) else t0_s) - t0_s
    offsets = ev.vision_stamps()
    late = count_between(offsets, t0_s + bound, t1_s) if math.isfinite(bound) else -1
    frozen_key = counter_key(failure_counter(FailureReason.FROZEN))
    frozen = ev.figure_change("vanishing_point_node", frozen_key, t0_s, t1_s)
    after = offsets[offsets > t1_s]
    back_s = float(after[0] - t1_s) if len(after) else math.inf
    phases = set(ev.controller_phases_between(t0_s, t1_s))
    ok = detected <= bound and late == 0 and frozen >= 1 and \
        frozen + len(outputs) <= images + 1 and back_s <= VISION_RESUME_S and \
        phases == {"corridor"}
    return Check(
        f"camera frozen {t0_s:.2f}-{t1_s:.2f} s", ok,
        f"{images} frames ({rate:.1f} Hz); {len(outputs)} processed before 'frozen', the "
        f"last {detected:.2f} s in; counted frozen +{frozen:.0f}; offsets after the "
        f"detection bound {late}; back {back_s:.2f} s after; controller {sorted(phases)}",
        f"'frozen' after max({frames_n} frames, {min_s:g} s) (+2 frames + latency = "
        f"{bound:.2f} s), no offsets while frozen, back within {VISION_RESUME_S:g} s, "
        "controller stays in 'corridor'")


def vision_lost_failsafe(rec: FaultFlightRecord, ev: FlightEvidence, t0_s: float
                         ) -> list[Check]:
    """Issue 15: the camera lost for good at t0 in the corridor, no mocap there. No vision
    output after t0 (frames in flight aside); the controller's failsafe within the
    odometry timeout of the observer's last prediction: at most vision_lead_s past the
    newest frame, less its stamp delay (max_gap_s when the lead is 0), the newest frame a
    frame's latency old; in its hold the vehicle brakes (the
    true horizontal speed at its end below VISION_LOST_STOPPED_M_S, or a tenth of the speed
    at its start); then level commands (the descent); it lands within VISION_LOST_DRIFT_M
    of where the failsafe began."""
    th = rec.thresholds
    lead = th.get("observer_vision_lead_s", 0.0)
    predicted = min(th.get("observer_max_gap_s", 0.5), lead - th.get(
        "observer_vision_stamp_delay_s", 0.0) if lead > 0 else math.inf)
    bound = FRAME_LATENCY_S + predicted + th.get("odometry_timeout_s", 0.1)
    hold = th.get("hold_s", 1.0)
    late = count_between(ev.vision_stamps(), t0_s + FRAME_LATENCY_S, ev.end_s)
    mocap = ev.log.mocap_position.t_s
    poses = count_between(mocap, t0_s, ev.end_s)
    checks = [Check("no mocap and no vision after the camera was lost", late == 0 and
                    poses == 0, f"{late} corridor offsets later than {FRAME_LATENCY_S:g} s "
                    f"after {t0_s:.2f} s; {poses} mocap poses after it (the last at "
                    f"{float(mocap[-1]) if len(mocap) else math.nan:.2f} s)", "0; 0")]
    starts = [t for t, p in ev.controller_phases if p == "failsafe" and t >= t0_s]
    if not starts:
        return [*checks, Check("failsafe after the vision was lost", False, "no failsafe",
                               f"within {bound:g} s")]
    start = starts[0]
    delay = start - t0_s
    checks.append(Check(f"failsafe {delay:.2f} s after the vision was lost", delay <= bound +
                        VISION_LOST_MARGIN_S, f"{delay:.2f} s",
                        f"<= a frame's latency + the observer's predictions "
                        f"({predicted:g} s) + odometry_timeout_s = {bound:g} s "
                        f"(+{VISION_LOST_MARGIN_S:g} s)"))
    v = ev.log.truth_velocity
    v0, v1 = (float(np.linalg.norm(x[:2])) for x in v.at(np.array([start, start + hold])))
    decay = th.get("velocity_decay_s", 0.0)
    checks.append(Check("failsafe brakes to a stop in its hold", decay > 0 and
                        v1 <= max(VISION_LOST_STOPPED_M_S, 0.1 * v0),
                        f"true horizontal speed {v0:.2f} -> {v1:.2f} m/s over hold_s {hold:g} "
                        f"s (velocity_decay_s {decay:g} s)",
                        f"velocity_decay_s > 0; <= max({VISION_LOST_STOPPED_M_S:g} m/s, a "
                        "tenth of the speed at the start)"))
    descent = ev.log.commands.between(start + hold + 0.05, start + th.get(
        "disarm_after_s", 8.0) - 0.05).values
    tilt = float(np.abs(descent[:, :3]).max()) if len(descent) else math.nan
    p = ev.log.truth_position
    p0, p_end = p.at(np.array([start]))[0], p.values[-1]
    drift = float(np.linalg.norm(p_end[:2] - p0[:2]))
    checks.append(Check("level descent, landed in place", tilt <= 1e-6 and
                        drift <= VISION_LOST_DRIFT_M,
                        f"max |roll|, |pitch|, |yaw rate| {tilt:.2g}; landed {drift:.2f} m "
                        "(horizontal) from where the failsafe began",
                        f"0; <= {VISION_LOST_DRIFT_M:g} m"))
    return checks
