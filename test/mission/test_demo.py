"""`./run demo` end to end, shortened: the whole graph as processes, fast mode, a short
corridor; the figures are read back from the written report. The default flight (issue
15: mocap in the room only, the corridor there and back on the camera alone) for both
vehicle/radio pairs; the old all-mocap flight (`--mocap-everywhere`, issue 9's acceptance)
for one."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from uav_corridor.bag.reader import read_messages

from ..bag.rosbags_check import assert_rosbags_reads_what_bag_reader_reads

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow
@pytest.mark.timeout(500)
@pytest.mark.parametrize("vehicle, radio", [("quad_plus", "dsm2"), ("hexa", "mavlink")])
def test_vision_only_corridor_meets_issue_15s_targets(tmp_path: Path, vehicle: str,
                                                       radio: str) -> None:
    """8 m corridor: the plan 4 m in and back, about 8 m without mocap, on the camera."""
    result = subprocess.run(
        [sys.executable, "-m", "uav_corridor", "demo", "--vehicle", vehicle, "--radio", radio,
         "--headless-fast", "--corridor-length", "8", "--hover", "3", "--free-ports",
         "--quiet", "--duration", "420", "--out", str(tmp_path)],
        cwd=ROOT, capture_output=True, text=True, timeout=480)
    runs = list(tmp_path.iterdir())
    assert len(runs) == 1, result.stdout + result.stderr
    report = runs[0] / "report.json"
    assert report.is_file(), result.stdout + result.stderr
    data = json.loads(report.read_text())
    v = data["metrics"]["vision_only"]
    context = f"{result.stdout}\n{result.stderr}\n{json.dumps(data['metrics'], indent=1)}"
    assert v is not None and v["distance_m"] > 6.0, context  # in and back without mocap
    assert data["metrics"]["contacts"] == 0, context
    assert v["lateral_rms_m"] <= 0.03 and v["vertical_rms_m"] <= 0.03, context
    assert v["yaw_rms_deg"] <= 1.0, context
    assert data["vision_only_drift_fraction"] <= 0.02, context
    assert v["path_lateral_rms_m"] <= 0.05 and v["path_vertical_rms_m"] <= 0.05, context
    assert v["closest_wall_m"] > 0.3, context
    assert data["complete"] and result.returncode == 0, context
    assert {"vision_only_error.png", "path_plan.png", "handover.png"} <= {
        p.name for p in runs[0].glob("*.png")}


@pytest.mark.slow
@pytest.mark.timeout(400)
@pytest.mark.parametrize("vehicle, radio", [("quad_plus", "dsm2")])
def test_short_corridor_mission_meets_the_acceptance_figures(
        tmp_path: Path, vehicle: str, radio: str) -> None:
    result = subprocess.run(
        [sys.executable, "-m", "uav_corridor", "demo", "--vehicle", vehicle, "--radio", radio,
         "--headless-fast", "--corridor-length", "4", "--hover", "3", "--free-ports",
         "--quiet", "--duration", "300", "--foxglove", "--mocap-everywhere",
         "--out", str(tmp_path)],
        cwd=ROOT, capture_output=True, text=True, timeout=380)
    runs = list(tmp_path.iterdir())
    assert len(runs) == 1, result.stdout + result.stderr
    report = runs[0] / "report.json"
    assert report.is_file(), result.stdout + result.stderr
    data = json.loads(report.read_text())
    metrics = data["metrics"]
    context = f"{result.stdout}\n{result.stderr}\n{json.dumps(metrics, indent=1)}"
    assert metrics["contacts"] == 0, context
    assert max(metrics["hover_rms_m"].values()) <= 0.03, context
    assert metrics["corridor_lateral_rms_frac"] <= 0.08, context
    assert metrics["vision_y_error_median"] <= 0.05, context
    assert metrics["vision_z_error_median"] <= 0.05, context
    # offsets matched to the truth in the short corridor phase (about 6 s): 17-60 seen,
    # fewer on a loaded machine (the vision runs at what the cores leave of 15 Hz)
    assert metrics["vision_samples"] >= 10, context
    assert data["complete"] and result.returncode == 0, context
    assert "**Verdict: mission complete**" in (runs[0] / "report.md").read_text()
    assert (runs[0] / "flight").is_dir() and list((runs[0] / "flight").glob("*.mcap"))
    # issue 18: the demo's bag opens in rosbags (same topics and counts), and foxglove_bridge
    # served every topic of the demo's Foxglove layout (its last /diagnostics in the bag)
    assert assert_rosbags_reads_what_bag_reader_reads(runs[0] / "flight", compare_values=False)
    bridge = [{kv.key: kv.value for kv in s.values} for m in read_messages(
        runs[0] / "flight", ["/diagnostics"]) for s in m.message.status
        if s.name == "foxglove_bridge"]
    assert bridge and bridge[-1]["layout missing"] == "", bridge[-1:]
    assert len(list(runs[0].glob("*.png"))) >= 4 + 1  # the plots and at least one frame
