"""Flight metrics on a log with known errors, and the written report."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from uav_corridor.common.corridor import CorridorGeometry
from uav_corridor.mission.flightlog import FlightLog, Series, phase_spans
from uav_corridor.mission.metrics import compute_metrics, verdict_criteria
from uav_corridor.mission.report import write_report

CORRIDOR = CorridorGeometry(origin_m=(4.0, 0.0, 1.25), length_m=10.0, width_m=2.0,
                            height_m=2.5)


def synthetic_log(hover_offset_m: float = 0.01, lateral_m: float = 0.05) -> FlightLog:
    """Hover at (0, 0, 1.25) for 10 s, then fly the corridor at 0.5 m/s, 0.05 m left."""
    t = np.arange(0.0, 40.0, 0.01)
    hover = t < 10.0
    x = np.where(hover, 0.0, 4.0 + 0.4 * (t - 10.0))
    y = np.where(hover, hover_offset_m, lateral_m)
    z = np.full_like(t, 1.25)
    truth = np.column_stack([x, y, z])
    setpoint = np.column_stack([x, np.zeros_like(t), z])
    vel = np.column_stack([np.where(hover, 0.0, 0.4), np.zeros_like(t), np.zeros_like(t)])
    vis_t = t[~hover][::3]
    vision = np.column_stack([np.full(len(vis_t), lateral_m / 1.0 + 0.02),
                              np.full(len(vis_t), -0.01)])
    return FlightLog(
        corridor=CORRIDOR, truth_position=Series(t, truth), truth_velocity=Series(t, vel),
        estimate_velocity=Series(t, vel + 0.01), setpoint_position=Series(t, setpoint),
        vision_offsets=Series(vis_t, vision),
        commands=Series(t, np.column_stack([np.zeros((len(t), 3)), np.full(len(t), 0.5),
                                            np.ones(len(t))])),
        phases=phase_spans([(0.0, "hover_start"), (10.0, "corridor"), (38.5, "landing")],
                           40.0),
        contacts=((39.0, (16.0, 0.0, 0.0)),))  # the touchdown


def test_metrics_measure_the_known_errors() -> None:
    m = compute_metrics(synthetic_log(), settle_s=1.0)
    assert m.hover_rms_m["hover_start#1"] == pytest.approx(0.01)
    assert m.corridor_lateral_rms_frac == pytest.approx(0.05)
    assert m.vision_y_error_median == pytest.approx(0.02)
    assert m.vision_z_error_median == pytest.approx(0.01)
    assert m.velocity_rms_m_s == pytest.approx(0.01 * math.sqrt(3))
    assert m.closest_wall_m == pytest.approx(0.95)
    assert (m.contacts, m.floor_contacts) == (0, 1)
    assert all(c.passed for c in verdict_criteria(m))


def test_verdict_fails_on_a_bad_hover() -> None:
    m = compute_metrics(synthetic_log(hover_offset_m=0.08), settle_s=1.0)
    failed = [c.name for c in verdict_criteria(m) if not c.passed]
    assert failed == ["hover position RMS (worst hover)"]


def test_report_writes_markdown_html_and_plots(tmp_path: Path) -> None:
    log = synthetic_log()
    frame = np.zeros((24, 32, 3), np.uint8)
    files = write_report(log, compute_metrics(log, settle_s=1.0), tmp_path,
                         frames=[(12.0, frame)], notes=["a note"])
    text = files.markdown.read_text()
    assert "**Verdict: mission complete**" in text
    assert "| corridor lateral RMS / half-width | 5.0 % |" in text
    assert {p.name for p in files.plots} == {"trajectory.png", "vision.png", "velocity.png",
                                             "commands.png"}
    assert all(p.stat().st_size > 10_000 for p in files.plots)
    assert "<b>Verdict: mission complete</b>" in files.html.read_text()
    assert files.frames[0].exists()
    data = json.loads(files.json.read_text())
    assert data["complete"] is True
    assert data["metrics"]["corridor_lateral_rms_frac"] == pytest.approx(0.05)


def test_a_floor_contact_in_flight_is_a_crash_not_a_touchdown() -> None:
    import dataclasses

    log = dataclasses.replace(synthetic_log(), contacts=((20.0, (9.0, 0.0, 0.0)),
                                                           (39.0, (16.0, 0.0, 0.0))))
    m = compute_metrics(log, settle_s=1.0)
    assert (m.contacts, m.floor_contacts) == (1, 1)
    assert [c.name for c in verdict_criteria(m) if not c.passed] == ["wall contacts"]


def vision_only_log(drift_m: float = 0.1) -> tuple[FlightLog, Series]:
    """Mocap in the room up to x = 0.5 m (t = 12.5 s), the camera alone 8 m in and back,
    mocap again from t = 55 s; the plan 0.3 m left; the truth 1 cm right of it and 1 cm
    low; the estimate 2 cm left and 1 cm high of the truth, yaw 0.5 deg off, and an x error
    growing to `drift_m` by re-acquisition."""
    t = np.arange(0.0, 60.0, 0.01)
    x = np.interp(t, [0, 10, 12.5, 32.5, 35, 55, 57.5, 60], [-4, -4, 0.5, 8.5, 8.5, 0.5, -0.5,
                                                            -0.5])
    plan = np.column_stack([x, np.full_like(t, 0.3), np.zeros_like(t)])
    truth = plan + np.array([0.0, -0.01, -0.01])
    vision = (t > 12.5) & (t < 55.0)
    drift = np.where(vision, drift_m * (t - 12.5) / 42.5, 0.0)
    estimate = truth + np.column_stack([drift, np.where(vision, 0.02, 0.0),
                                        np.where(vision, 0.01, 0.0)])
    w = CORRIDOR.to_world
    mocap_t = t[~vision]
    yaw = Series(t, np.zeros_like(t))
    log = FlightLog(
        corridor=CORRIDOR, truth_position=Series(t, w(truth)),
        truth_velocity=Series(t, np.gradient(w(truth), t, axis=0)),
        estimate_position=Series(t, w(estimate)),
        estimate_velocity=Series(t, np.gradient(w(estimate), t, axis=0)),
        setpoint_position=Series(t, w(plan)),
        phases=phase_spans([(0.0, "hover_start"), (10.0, "corridor"), (32.5, "hover_end"),
                            (35.0, "corridor_back"), (57.5, "hover_back")], 60.0),
        mocap_position=Series(mocap_t, w(truth[~vision])),
        estimate_yaw=Series(t, np.where(vision, math.radians(0.5), 0.0)))
    return log, yaw


def test_the_vision_only_segment_is_measured() -> None:
    from uav_corridor.mission.vision_metrics import vision_only_metrics

    log, yaw = vision_only_log()
    v = vision_only_metrics(log, yaw)
    assert v is not None
    assert v.start_s == pytest.approx(12.5, abs=0.02) and v.end_s == pytest.approx(55.0,
                                                                                  abs=0.02)
    assert v.lateral_rms_m == pytest.approx(0.02, abs=1e-3)
    assert v.vertical_rms_m == pytest.approx(0.01, abs=1e-3)
    assert v.yaw_rms_deg == pytest.approx(0.5, abs=0.01)
    assert v.distance_m == pytest.approx(16.0, abs=0.05)
    assert v.drift_m == pytest.approx(0.1, abs=0.005)
    assert v.drift_fraction == pytest.approx(0.1 / 16.0, rel=0.02)
    assert v.path_lateral_rms_m == pytest.approx(0.01, abs=1e-3)
    assert v.path_vertical_rms_m == pytest.approx(0.01, abs=1e-3)
    assert v.closest_wall_m == pytest.approx(1.0 - 0.29, abs=1e-3)


@pytest.mark.parametrize("hole_s, vision_only", [(0.9, False), (2.5, True)])
def test_a_short_hole_in_the_recorded_mocap_is_no_vision_only_segment(
        hole_s: float, vision_only: bool) -> None:
    """Mocap all flight (100 Hz) with one hole in the corridor: a bag gap of a loaded
    machine (0.9 s) keeps issue 9's verdict; a real hand-over (2.5 s) is a segment."""
    from uav_corridor.mission.vision_metrics import vision_only_metrics

    log = synthetic_log()
    t = log.truth_position.t_s
    keep = (t < 20.0) | (t >= 20.0 + hole_s)
    log = FlightLog(**{**log.__dict__, "estimate_position": log.truth_position,
                       "mocap_position": Series(t[keep], log.truth_position.values[keep])})
    v = vision_only_metrics(log)
    assert (v is not None) is vision_only
    if v is not None:
        assert v.start_s == pytest.approx(19.99) and v.end_s == pytest.approx(20.0 + hole_s)


def test_the_vision_scenario_has_issue_15s_verdict(tmp_path: Path) -> None:
    log, yaw = vision_only_log(drift_m=0.5)  # 3 % of the distance: beyond the 2 %
    orientation = Series(yaw.t_s, np.column_stack([np.zeros((len(yaw), 3)),
                                                   np.ones(len(yaw))]))
    m = compute_metrics(log, truth_orientation=orientation)
    failed = [c.name for c in verdict_criteria(m) if not c.passed]
    assert failed == ["along-corridor drift at re-acquisition / distance without mocap"]
    files = write_report(log, m, tmp_path, truth_orientation=orientation)
    assert {p.name for p in files.plots} >= {"vision_only_error.png", "path_plan.png",
                                               "handover.png"}
    data = json.loads(files.json.read_text())
    assert data["metrics"]["vision_only"]["lateral_rms_m"] == pytest.approx(0.02, abs=1e-3)
    assert data["vision_only_drift_fraction"] == pytest.approx(0.5 / 16, rel=0.02)


@pytest.mark.parametrize(("key", "value", "row"), [
    ("latency_ms p50", "3.553e-12", ("latency p50", "0", "ms")),
    ("processed rate (Hz)", "14.98712", ("processed rate", "14.99", "Hz")),
    ("updated count", "1924", ("updated", "1924", "count")),
    ("compute_ms p99", "0.0123456", ("compute p99", "0.01235", "ms")),
    ("travelled_m", "10.7139", ("travelled", "10.71", "m")),
    ("mode", "vision", ("mode", "vision", "")),
])
def test_node_figures_are_rows_with_units_and_sensible_rounding(
        key: str, value: str, row: tuple[str, str, str]) -> None:
    from uav_corridor.mission.node_table import figure_row

    assert figure_row(key, value) == row


def test_the_html_nodes_section_is_a_table_per_node(tmp_path: Path) -> None:
    log = synthetic_log()
    log = FlightLog(**{**log.__dict__, "node_figures": {
        "velocity_observer": {"latency_ms p50": "3.553e-12", "updated count": "12"}}})
    files = write_report(log, compute_metrics(log, settle_s=1.0), tmp_path)
    page = files.html.read_text()
    assert "<h3>velocity_observer</h3>" in page
    assert "<td>latency p50</td><td>0</td><td>ms</td>" in page
    assert "e-12" not in page
