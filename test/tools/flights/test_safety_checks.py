"""The checks of the safety findings (R4, R5, R8, R10) on hand-made flights: each passes
the outcome it expects and fails the one it must catch."""

from __future__ import annotations

import dataclasses

import numpy as np

from uav_corridor.mission.flightlog import Series
from uav_corridor.tools.flights.evidence import DiagnosticSample, FlightEvidence
from uav_corridor.tools.flights.safety_checks import (
    arming_confirmed,
    camera_frozen,
    controller_resumed,
    disarms,
    never_disarmed_in_the_air,
    not_flying_stop,
)

from .test_outcomes import T, flight, record


def with_(ev: FlightEvidence, diagnostics: dict[str, list[tuple[float, dict]]] | None = None,
          **fields: object) -> FlightEvidence:
    """`ev` with more nodes' /diagnostics and other fields replaced."""
    diag = dict(ev.diagnostics)
    for node, samples in (diagnostics or {}).items():
        diag[node] = tuple(DiagnosticSample(t, 0, "", v) for t, v in samples)
    return dataclasses.replace(ev, diagnostics=diag, **fields)


def with_thresholds(**thresholds: float) -> object:
    rec = record()
    return dataclasses.replace(rec, thresholds={**rec.thresholds, **thresholds})


def armed(t: float, value: bool, **extra: str) -> tuple[float, dict[str, str], str]:
    return (t, {"armed": str(value), **extra}, "running")


# --- R10: never a disarm in the air -------------------------------------------------------------

def test_a_disarm_in_the_air_shows_as_a_free_fall() -> None:
    fall = 10.0 + np.sqrt(2 * 1.25 / 9.81)
    z = np.where(T < 10.0, 1.25, np.maximum(1.25 - 0.5 * 9.81 * (T - 10.0) ** 2, 0.0))
    sim = [armed(9.0, True), armed(11.0, False)]
    ev = flight(z, sim=sim)
    (when, height), = disarms(ev)
    assert abs(when - 10.0) < 0.05 and height > 1.2
    check = never_disarmed_in_the_air(ev)
    assert not check.passed and "free falls from above 0.1 m: 1" in check.measured
    assert fall < 11.0


def test_a_disarm_on_the_floor_passes() -> None:
    z = np.where(T < 10.0, 1.25, np.maximum(1.25 - 0.3 * (T - 10.0), 0.02))  # landing
    ev = flight(z, sim=[armed(14.0, True), armed(16.0, False)])
    check = never_disarmed_in_the_air(ev)
    assert check.passed and "16.00 s at 0.020 m" in check.measured


# --- R10: the restarted controller hovers where the vehicle is -------------------------------

def resumed_flight(after_start: str) -> FlightEvidence:
    phases = [(0.0, "hover"), (10.0, "corridor"), (12.5, "starting"), (12.6, after_start),
              (14.0, "corridor")]
    ev = flight(phases=phases)
    return with_(ev, {"position_controller": [
        (9.0, {"resumed in flight count": "0"}), (13.0, {"resumed in flight count": "1"})]})


def test_a_restarted_controller_must_come_up_in_hover() -> None:
    rec = record(kills=[{"node": "position_controller", "t_s": 12.0}])
    check = controller_resumed(rec, resumed_flight("hover"))
    assert check.passed, check.measured
    assert "in hover 1.40 s" in check.measured
    assert not controller_resumed(rec, resumed_flight("disarmed")).passed


def test_a_restarted_controller_must_not_command_a_disarm() -> None:
    rec = record(kills=[{"node": "position_controller", "t_s": 12.0}])
    ev = resumed_flight("hover")
    commands = ev.log.commands.values.copy()
    commands[(T > 12.5) & (T < 12.55), 4] = 0.0  # "disarmed" published before the decision
    log = dataclasses.replace(ev.log, commands=Series(T, commands))
    check = controller_resumed(rec, dataclasses.replace(ev, log=log))
    assert not check.passed and "disarm commands 0" not in check.measured


# --- R5: commanded to fly, not flying ----------------------------------------------------------

def stopped_flight(stop_s: float | None) -> FlightEvidence:
    phases = [(0.0, "hover"), (10.0, "corridor")]
    mission = ((0.0, "hover_start"), (10.0, "corridor"))
    if stop_s is not None:
        phases += [(stop_s, "not_flying"), (stop_s + 1.5, "disarmed")]
        mission += ((stop_s, "failed: the vehicle did not fly as commanded"),)
    ev = flight(phases=phases)
    counts = "1" if stop_s is not None else "0"
    return with_(ev, {"position_controller": [(9.0, {}), (20.0, {
        "not flying stops count": counts})]}, mission_phases=mission)


def test_not_flying_must_be_noticed_in_time_and_fail_the_mission() -> None:
    rec = with_thresholds(not_flying_window_s=0.6, not_flying_confirm_s=0.1)
    check = not_flying_stop(rec, stopped_flight(13.1), 12.0)
    assert check.passed, check.measured
    assert "not_flying 0.90 s after the vehicle stopped obeying" in check.measured
    assert not not_flying_stop(rec, stopped_flight(15.0), 12.0).passed  # too late
    assert not not_flying_stop(rec, stopped_flight(None), 12.0).passed  # never


# --- R4: arming confirmed before the climb ------------------------------------------------------

def arming_flight(climb_s: float) -> FlightEvidence:
    commands = np.tile([0.0, 0.0, 0.0, 0.0, 1.0], (len(T), 1))
    commands[climb_s <= T, 3] = 0.6
    ev = flight(commands=commands, sim=[
        (9.0, {"mavlink arm_refused": "3", "mavlink arm_requests": "5"}, "running")])
    return with_(ev, {"radio_bridge": [(9.0, {"arm retries": "4"})],
                      "position_controller": [(9.0, {"takeoff aborts count": "0"})]},
                 arming_reports=((1.0, "disarmed"), (2.0, "arming"), (4.9, "armed")))


def test_the_climb_must_start_after_the_vehicle_reports_armed() -> None:
    rec = with_thresholds(fc_refuse_arm_requests=3.0, arming_timeout_s=5.0)
    check = arming_confirmed(rec, arming_flight(5.0))
    assert check.passed, check.measured
    assert "'armed' 2.90 s later" in check.measured
    early = arming_confirmed(rec, arming_flight(4.0))
    assert not early.passed and "climb -0.90 s" in early.measured


# --- R8: a frozen camera -------------------------------------------------------------------------

def frozen_flight(outputs_until_s: float, offsets_inside: bool = False) -> FlightEvidence:
    frames = np.arange(0.0, 30.0, 1 / 15)
    processed = frames[(frames < 20.0) | (frames > 24.0) |
                       ((frames >= 20.0) & (frames <= outputs_until_s))]
    offsets = frames if offsets_inside else processed
    ev = flight(offsets=offsets, images=frames, phases=[(0.0, "hover"), (10.0, "corridor")])
    return with_(ev, {"vanishing_point_node": [
        (19.5, {"reason: frozen count": "0"}), (24.5, {"reason: frozen count": "48"})]},
        segment_stamps=processed)


def test_the_vision_must_report_frozen_and_go_quiet() -> None:
    rec = with_thresholds(frozen_max_unchanged_frames=10.0, frozen_min_unchanged_s=0.5)
    check = camera_frozen(rec, frozen_flight(20.7), 20.0, 24.0)
    assert check.passed, check.measured
    late = camera_frozen(rec, frozen_flight(21.8), 20.0, 24.0)  # 27 frames: not detected
    assert not late.passed
    stale = camera_frozen(rec, frozen_flight(20.7, offsets_inside=True), 20.0, 24.0)
    assert not stale.passed  # offsets went on while frozen
