"""The checks shared by the fault scenarios, and what they read off a recorded flight.

Each check reads the flight's bag (`FlightEvidence`: ground truth, commands, controller and
mission phases, vision outputs, every node's /diagnostics) and the flight record (which
faults were applied when, the proxy's counters, the thresholds the nodes ran with), and
says what it measured against what was expected. Times are sim time.
"""

from __future__ import annotations

import math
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


def count_between(stamps: np.ndarray, t0_s: float, t1_s: float) -> int:
    return int(np.count_nonzero((stamps >= t0_s) & (stamps <= t1_s)))


def fmt_s(t: float) -> str:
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
                 ", ".join(fmt_s(t) for t in hits) or "none", "none")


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
    offsets = count_between(ev.vision_stamps(), inner0, t1_s)
    images = count_between(ev.image_stamps, inner0, t1_s)
    processed = count_between(ev.segment_stamps, inner0, t1_s)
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
    vision nodes, odometry for the mocap chain, commands for the controller, and for the
    radio bridge the sim's reports of radio commands received (1 Hz)."""
    if node in ("mocap_bridge", "velocity_observer"):
        return ev.log.estimate_position.t_s
    if node == "position_controller":
        return ev.log.commands.t_s
    if node == "radio_bridge":
        times, last = [], math.nan
        for sample in ev.samples("sim_node"):
            n = sample.number("dsm2 commands") + sample.number("mavlink commands")
            if math.isfinite(last) and n > last:
                times.append(sample.t_s)
            last = n if math.isfinite(n) else last
        return np.array(times)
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
    killed = {k["node"] for k in rec.kills}  # the script's own kills are not "others"
    others = sorted({e["name"] for e in exits if e["name"] not in killed})
    outputs = node_outputs(ev, node)
    back = outputs[outputs > t_kill + 0.5]
    t_back = float(back[0]) if len(back) else math.inf
    reports = [s.t_s for s in ev.samples(node) if s.t_s > t_back]
    watched = ("mocap_bridge", "velocity_observer", "position_controller", "camera_node",
               "sim_node", "radio_bridge")
    # every other node reported within two of its 1 Hz /diagnostics periods of the kill
    # (a container building a restarted member may skip one beat; its loop runs on)
    alive = all(any(t_kill <= s.t_s <= max(t_back, t_kill + 2.0) for s in ev.samples(name))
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
    count = count_between(ev.vision_stamps(), t_kill + 0.5, first)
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
    # the receiver reports at 1 Hz and takes the last frames of the burst a tick later: the
    # first report half a second past the burst has them all (nothing else damages frames)
    counted = sum(ev.figure_change("sim_node", k, t0_s, t1_s + 0.5) for k in keys)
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
