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
