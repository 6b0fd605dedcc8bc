"""The expected outcome of each fault scenario, checked on the recorded flight.

Each check reads the flight's bag (`FlightEvidence`: ground truth, commands, controller and
mission phases, vision outputs, every node's /diagnostics) and the flight record (which
faults were applied when, the proxy's counters, the thresholds the nodes ran with), and
says what it measured against what was expected. Times are sim time.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from uav_corridor.mission.metrics import FLOOR_TOLERANCE_M, verdict_criteria
from uav_corridor.ros.vision_scaffold import failure_counter
from uav_corridor.tools.flights.evidence import FlightEvidence
from uav_corridor.tools.flights.faults import FaultFlightRecord
from uav_corridor.util.health import counter_key
from uav_corridor.vision.types import FailureReason

#: a frame relayed just before a camera fault began may still be stamped up to this late
FRAME_LATENCY_S = 0.15
#: vision output must be back this soon after a camera fault ends (camera_node may reopen)
VISION_RESUME_S = 3.0
#: the vehicle counts as level below this roll and pitch
LEVEL_RAD = math.radians(3.0)
#: a failsafe must begin within the odometry timeout plus this much (node scheduling)
FAILSAFE_MARGIN_S = 0.15
#: loss fraction measured on a link may differ from the scripted probability by this much
LOSS_TOLERANCE = 0.05
#: flight phases: a floor contact in one of them is not a touchdown
FLIGHT_PHASES = ("hover_start", "corridor", "hover_end", "return")


@dataclass(frozen=True)
class Check:
    name: str
    passed: bool
    measured: str
    expected: str

    def as_dict(self) -> dict[str, object]:
        return {"name": self.name, "passed": self.passed, "measured": self.measured,
                "expected": self.expected}


# --- what the record and the bag show ---------------------------------------------------------

def floor_z(ev: FlightEvidence) -> float:
    c = ev.log.corridor
    return c.origin_m[2] - c.half_height_m


def collisions(ev: FlightEvidence) -> list[tuple[float, tuple[float, float, float]]]:
    """Contacts off the floor plane: walls, ceiling, doors."""
    top = floor_z(ev) + FLOOR_TOLERANCE_M
    return [(t, p) for t, p in ev.log.contacts if p[2] > top]


def floor_contacts(ev: FlightEvidence, t0_s: float = -math.inf, t1_s: float = math.inf
                   ) -> list[float]:
    top = floor_z(ev) + FLOOR_TOLERANCE_M
    return [t for t, p in ev.log.contacts if p[2] <= top and t0_s <= t <= t1_s]


def in_flight_phases(ev: FlightEvidence, t_s: float) -> bool:
    return any(span.name in FLIGHT_PHASES and span.start_s <= t_s < span.end_s
               for span in ev.log.phases)


def speed_at(ev: FlightEvidence, t_s: float) -> float:
    """True speed just before `t_s` (the impact speed of a contact at t_s)."""
    v = ev.log.truth_velocity.between(t_s - 0.05, t_s)
    return float(np.linalg.norm(v.values, axis=1).max()) if len(v) else math.nan


def tilt_max_rad(ev: FlightEvidence, t0_s: float, t1_s: float) -> float:
    q = ev.truth_orientation.between(t0_s, t1_s)
    if not len(q):
        return math.nan
    zyx = Rotation.from_quat(q.values).as_euler("ZYX")
    return float(np.abs(zyx[:, 1:]).max())


def failsafe_spans(ev: FlightEvidence, t0_s: float, t1_s: float
                   ) -> list[tuple[float, float, str, str]]:
    """Controller failsafe spans starting in [t0, t1]: (start, end, phase before, after)."""
    changes = list(ev.controller_phases)
    out = []
    for i, (t, phase) in enumerate(changes):
        if phase != "failsafe" or not t0_s <= t <= t1_s:
            continue
        before = changes[i - 1][1] if i else ""
        end, after = (changes[i + 1] if i + 1 < len(changes) else (ev.end_s, ""))
        out.append((t, end, before, after))
    return out


def commands_between(ev: FlightEvidence, t0_s: float, t1_s: float) -> np.ndarray:
    """(N, 5) commands stamped in [t0, t1): roll, pitch, yaw rate, thrust, armed."""
    return ev.log.commands.between(t0_s, t1_s).values


def sim_samples(ev: FlightEvidence, t0_s: float, t1_s: float, key: str) -> list[float]:
    return [s.number(key) for s in ev.samples("sim_node") if t0_s <= s.t_s <= t1_s]


def _count(stamps: np.ndarray, t0_s: float, t1_s: float) -> int:
    return int(np.count_nonzero((stamps >= t0_s) & (stamps <= t1_s)))


def _fmt_s(t: float) -> str:
    return f"{t:.2f} s"


# --- checks shared by the scenarios ---------------------------------------------------------

def mission_ends(ev: FlightEvidence, expected: str) -> Check:
    final = ev.final_mission_phase or "none"
    return Check(f"mission ends {expected}", final.startswith(expected), final, expected)


def no_collision(ev: FlightEvidence) -> Check:
    hits = collisions(ev)
    text = ", ".join(f"{t:.2f} s at ({p[0]:.2f}, {p[1]:.2f}, {p[2]:.2f})" for t, p in hits)
    return Check("no wall or ceiling contact", not hits, text or "none", "none")


def no_floor_contact_in_flight(ev: FlightEvidence) -> Check:
    hits = [t for t in floor_contacts(ev) if in_flight_phases(ev, t)]
    return Check("no floor contact while flying", not hits,
                 ", ".join(_fmt_s(t) for t in hits) or "none", "none")


def acceptance(ev: FlightEvidence) -> list[Check]:
    out = []
    for c in verdict_criteria(ev.metrics):
        if c.name == "wall contacts":
            continue  # no_collision / no_floor_contact_in_flight say more
        out.append(Check(f"acceptance: {c.name}", c.passed, f"{c.value:.4g} {c.unit}".strip(),
                         f"<= {c.limit:g} {c.unit}".strip()))
    return out


def random_loss(rec: FaultFlightRecord, link: str, direction: str, probability: float
                ) -> Check:
    counters = rec.proxy.get(link, {})
    received = counters.get(f"{direction} received", 0)
    lost = counters.get(f"{direction} lost", 0)
    fraction = lost / received if received else math.nan
    ok = received > 100 and abs(fraction - probability) <= LOSS_TOLERANCE
    return Check(f"{link} {direction}: {probability:.0%} random loss applied", ok,
                 f"{lost} of {received} datagrams ({fraction:.1%})",
                 f"{probability:.0%} +- {LOSS_TOLERANCE:.0%} of > 100")


def dropout_rides_through(rec: FaultFlightRecord, ev: FlightEvidence, t0_s: float,
                          t1_s: float) -> Check:
    """A mocap dropout shorter than the observer's max_gap_s is predicted through by its
    filter (no restart of the estimate) and, with the observer's drop-out predictions on,
    by the controller too (no failsafe); without them (the lockstep graph) it costs a
    failsafe shorter than hold_s after which the interrupted phase carries on."""
    th = rec.thresholds
    hold, max_gap = th.get("hold_s", 1.0), th.get("observer_max_gap_s", 0.5)
    predicting = th.get("observer_predict_after_s", 0.0) > 0
    spans = failsafe_spans(ev, t0_s, t1_s + 0.2)
    gaps = ev.figure_change("velocity_observer", "reinitialised_gap count", t0_s, t1_s + 1.0)
    short = t1_s - t0_s < max_gap - FAILSAFE_MARGIN_S
    resumed = all(end - start < hold and after == before
                  for start, end, before, after in spans)
    passed = (not spans if predicting and short else resumed) and \
        (not gaps > 0 if short else True)  # nan: never counted
    expected = ("no failsafe" if predicting and short else
                f"no failsafe, or one shorter than hold_s = {hold:g} s resuming the "
                "interrupted phase") + (f"; no restart of the estimate (max_gap_s = "
                                        f"{max_gap:g} s)" if short else "")
    text = "; ".join(f"failsafe {s:.2f}-{e:.2f} s ({e - s:.2f} s): {b} -> failsafe -> {a}"
                     for s, e, b, a in spans) or "no failsafe"
    text += f"; observer restarts after a gap: {gaps:.0f}"
    return Check(f"{t1_s - t0_s:.1f} s mocap dropout at {t0_s:.2f} s ridden through",
                 passed, text, expected)


def no_other_failsafe(ev: FlightEvidence, allowed: list[tuple[float, float]]) -> Check:
    """No controller failsafe began outside the given windows."""
    stray = [s for s in failsafe_spans(ev, -math.inf, math.inf)
             if not any(a <= s[0] <= b for a, b in allowed)]
    return Check("no controller failsafe outside the mocap dropouts", not stray,
                 ", ".join(f"{s:.2f}-{e:.2f} s" for s, e, _b, _a in stray) or "none", "none")


def camera_fault(rec: FaultFlightRecord, ev: FlightEvidence, kind: str, t0_s: float,
                 t1_s: float) -> Check:
    """Vision reports nothing during the fault, the controller flies on mocap alone (stays
    in its phase, within the acceptance figure) and vision comes back after it."""
    inner0 = t0_s + FRAME_LATENCY_S
    offsets = _count(ev.vision_stamps(), inner0, t1_s)
    images = _count(ev.image_stamps, inner0, t1_s)
    processed = _count(ev.segment_stamps, inner0, t1_s)
    after = ev.vision_stamps()[(ev.vision_stamps() > t1_s)]
    back_s = float(after[0] - t1_s) if len(after) else math.inf
    phases = set(ev.controller_phases_between(t0_s, t1_s))
    truth = ev.truth_between(t0_s, t1_s)
    c = ev.log.corridor
    lateral = c.to_corridor(truth.values)[:, 1] / c.half_width_m if len(truth) else []
    rms = float(np.sqrt(np.mean(np.square(lateral)))) if len(lateral) else math.nan
    frames_ok = images == 0 if kind == "freeze" else processed > 0
    reasons = ""
    if kind in ("black", "blank"):
        too_few = counter_key(failure_counter(FailureReason.TOO_FEW_SEGMENTS))
        grew = ev.figure_change("vanishing_point_node", too_few, t0_s, t1_s)
        frames_ok = frames_ok and grew > 0
        reasons = f", 'too few segments' +{grew:.0f}"
    ok = (offsets == 0 and frames_ok and back_s <= VISION_RESUME_S and phases == {"corridor"}
          and rms <= 0.08)
    return Check(
        f"camera {kind} {t0_s:.2f}-{t1_s:.2f} s", ok,
        f"offsets {offsets}, images {images}, frames processed {processed}{reasons}; "
        f"offsets back after {back_s:.2f} s; controller {sorted(phases)}; lateral RMS "
        f"{rms:.3f} of the half-width",
        f"no offsets ({'no images' if kind == 'freeze' else 'frames processed, not ok'}), "
        f"offsets back within {VISION_RESUME_S:g} s, controller stays in 'corridor', "
        "lateral RMS <= 0.08")


def node_outputs(ev: FlightEvidence, node: str) -> np.ndarray:
    """Stamps of what a killed node's restart brings back: the vision's segments for the
    vision nodes, odometry for the mocap chain."""
    if node in ("mocap_bridge", "velocity_observer"):
        return ev.log.estimate_position.t_s
    return ev.segment_stamps


def node_restarted(rec: FaultFlightRecord, ev: FlightEvidence, node: str) -> Check:
    """The killed node was restarted by its policy, nothing else exited, the others kept
    reporting through the outage and the node's output came back."""
    kills = [k["t_s"] for k in rec.kills if k["node"] == node]
    exits = [e for e in rec.events if e["kind"] == "exited"]
    restarted = [e for e in rec.events if e["kind"] == "restarted" and e["name"] == node]
    if not kills:
        return Check(f"{node} killed and restarted", False, "never killed", "killed")
    t_kill = kills[0]
    others = sorted({e["name"] for e in exits if e["name"] != node})
    outputs = node_outputs(ev, node)
    back = outputs[outputs > t_kill + 0.5]
    t_back = float(back[0]) if len(back) else math.inf
    reports = [s.t_s for s in ev.samples(node) if s.t_s > t_back]
    watched = ("mocap_bridge", "velocity_observer", "position_controller", "camera_node",
               "sim_node", "radio_bridge")
    alive = all(any(t_kill <= s.t_s <= max(t_back, t_kill + 1.0) for s in ev.samples(name))
                for name in watched if name != node)
    ok = (bool(restarted) and all(e["exit_code"] == -9 for e in exits if e["name"] == node)
          and not others and bool(reports) and alive)
    return Check(
        f"{node} killed at {t_kill:.2f} s and restarted", ok,
        f"restarts {len(restarted)}, other exits {others or 'none'}; its output back at "
        f"{t_back:.2f} s ({t_back - t_kill:.2f} s later); the other nodes kept reporting: "
        f"{alive}", "one restart (SIGKILL, exit -9), no other node exits, its output comes "
        "back, the others keep running")


def vision_back_before(rec: FaultFlightRecord, ev: FlightEvidence, node: str) -> Check:
    """After a vision node's restart the corridor offsets return before the camera faults
    (so that the faults are met by the restarted node)."""
    t_kill = min((k["t_s"] for k in rec.kills if k["node"] == node), default=math.inf)
    cameras = [w[0] for k in ("freeze", "black", "blank") for w in rec.windows("camera", k)]
    first = min(cameras, default=math.inf)
    count = _count(ev.vision_stamps(), t_kill + 0.5, first)
    return Check(f"corridor offsets again after {node}'s restart", count > 0,
                 f"{count} offsets between {t_kill + 0.5:.2f} s and {first:.2f} s",
                 "> 0 before the first camera fault")


def largest_gap_s(stamps: np.ndarray, t0_s: float, t1_s: float) -> float:
    """The longest interval without a stamp in [t0, t1] (edges included)."""
    inside = stamps[(stamps >= t0_s) & (stamps <= t1_s)]
    edges = np.concatenate(([t0_s], inside, [t1_s]))
    return float(np.diff(edges).max())


def rides_out_restart(rec: FaultFlightRecord, ev: FlightEvidence, node: str) -> Check:
    """A node of the mocap chain restarting: odometry stops until it is back. The controller
    rides through a gap shorter than odometry_timeout_s, else it fails safe and flies on
    once odometry is back; either way no floor contact and no disarm."""
    t_kill = min((k["t_s"] for k in rec.kills if k["node"] == node), default=math.inf)
    outputs = node_outputs(ev, node)
    back = outputs[outputs > t_kill]
    t_back = float(back[0]) if len(back) else math.inf
    gap = largest_gap_s(outputs, t_kill - 0.2, min(t_back, ev.end_s) + 0.2)
    spans = failsafe_spans(ev, t_kill, t_kill + gap + 0.5)
    after = spans[0][3] if spans else ""
    touched = floor_contacts(ev, t_kill, t_back + 1.0)
    timeout = rec.thresholds.get("odometry_timeout_s", 0.1)
    ok = math.isfinite(t_back) and not touched and (
        (not spans and gap <= timeout + 0.05) or after in ("hover", "corridor"))
    text = (f"failsafe {spans[0][0]:.2f}-{spans[0][1]:.2f} s, then {after}" if spans
            else "no failsafe")
    return Check(f"controller through {node}'s restart", ok,
                 f"odometry gap {gap:.2f} s (sim), {text}; floor contacts {len(touched)}",
                 f"a gap <= odometry_timeout_s {timeout:g} s ridden through, or a failsafe "
                 "then hover/corridor; no floor contact")


def corruption_counted(rec: FaultFlightRecord, ev: FlightEvidence, kind: str, t0_s: float,
                       t1_s: float) -> Check:
    """Damaged radio frames are counted by the sim's receiver and change nothing: no
    receiver failsafe, no disarm, no jolt."""
    link = rec.radio or "dsm2"
    counters = rec.proxy.get(link, {})
    damaged = counters.get("forward corrupted", 0) + counters.get("forward truncated", 0)
    keys = (tuple(f"mavlink {k}" for k in ("bad_data", "truncated", "unsupported"))
            if link == "mavlink" else
            tuple(f"dsm2 {k}" for k in ("truncated", "oversized", "unknown_system",
                                         "malformed")))
    counted = sum(ev.figure_change("sim_node", k, t0_s, t1_s) for k in keys)
    failsafes = ev.figure_change("sim_node", "failsafes", t0_s - 0.5, t1_s + 0.5)
    armed = sim_samples(ev, t0_s, t1_s + 1.0, "armed")
    truth = ev.truth_between(t0_s, t1_s + 1.0)
    setpoint = ev.log.setpoint_position.at(truth.t_s)
    jolt = float(np.nanmax(np.linalg.norm(truth.values - setpoint, axis=1))) if len(truth) \
        else math.nan
    exact = counted == damaged if kind == "truncate" else counted > 0
    ok = damaged > 0 and exact and failsafes == 0 and bool(armed) and \
        all(a == 1.0 for a in armed) and jolt <= 0.05
    return Check(
        f"{kind} {link} burst {t0_s:.2f}-{t1_s:.2f} s", ok,
        f"{damaged} damaged, {counted:.0f} counted by the receiver ({', '.join(keys)}); "
        f"receiver failsafes {failsafes:.0f}; armed {sorted(set(armed))}; largest position "
        f"error {jolt * 100:.1f} cm",
        ("every one" if kind == "truncate" else "some") + " counted, no receiver failsafe, "
        "stays armed, position error <= 5 cm")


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
              f"{', '.join(_fmt_s(t) for t in warned[:2]) or 'never'}",
              f"after fc.failsafe_timeout_s = {timeout:g} s without a valid frame"),
        Check("level descent to the floor", tilt <= LEVEL_RAD and bool(touchdown)
              and z[1] < z[0] - 0.5, f"max tilt {math.degrees(tilt):.1f} deg; z "
              f"{z[0]:.2f} -> {z[1]:.2f} m; touchdown at "
              f"{_fmt_s(t_down) if touchdown else 'none'}",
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
    checks = [no_collision(ev)]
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
    checks = [no_collision(ev)]
    for kind in ("corrupt", "truncate"):
        for t0, t1 in rec.windows("radio", kind):
            checks.append(corruption_counted(rec, ev, kind, t0, t1))
    for t0, t1 in rec.windows("radio", "blackout"):
        checks += receiver_failsafe(rec, ev, t0, t1)
        checks.append(disarmed_on_floor(rec, ev, t0, 0.0, "receiver"))
    return checks


EVALUATIONS: dict[str, Callable[[FaultFlightRecord, FlightEvidence], list[Check]]] = {
    "ride_through": _ride_through, "mocap_lost": _mocap_lost, "radio_lost": _radio_lost}


def evaluate(rec: FaultFlightRecord, ev: FlightEvidence) -> list[Check]:
    """The scenario's checks (a script without a built-in scenario gets the common ones)."""
    judge = EVALUATIONS.get(rec.scenario)
    if judge is None:
        return [no_collision(ev), no_floor_contact_in_flight(ev)]
    return judge(rec, ev)
