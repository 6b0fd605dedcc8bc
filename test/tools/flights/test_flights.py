"""The fault scenarios (issues 10 and 17) flown in the closed loop (fast mode, short
corridors), judged on the recorded flight: every check of `faults.outcomes` (written to
faults.json by `uav-corridor faults`) and, read straight from the bag, the core claim of
each scenario."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from uav_corridor.faults.scenarios import SCENARIOS, Scenario
from uav_corridor.graph.spec import load_graph
from uav_corridor.mission.demo import corridor_of
from uav_corridor.mission.sequencer import MissionFailure
from uav_corridor.tools.flights.evidence import FlightEvidence, read_evidence
from uav_corridor.tools.flights.faults import FaultFlightRecord
from uav_corridor.tools.flights.outcomes import collisions, floor_z
from uav_corridor.tools.flights.safety_checks import disarms, free_falls
from uav_corridor.util.paths import config_dir

ROOT = Path(__file__).resolve().parents[2]


def fly(name: str, out: Path, *script: str) -> tuple[FaultFlightRecord, FlightEvidence, str]:
    which = ["--script", *script, "--name", name] if script else [name]
    result = subprocess.run(
        [sys.executable, "-m", "uav_corridor", "faults", *which, "--quiet", "--out", str(out)],
        cwd=ROOT, capture_output=True, text=True, timeout=380)
    log = f"{result.stdout}\n{result.stderr}"
    records = list(out.glob("*/faults.json"))
    assert len(records) == 1, log
    record = FaultFlightRecord.read(records[0])
    assert record.bag, log
    base = load_graph(config_dir() / "graphs" / "corridor_flight.yaml", config_dir())
    scenario = SCENARIOS.get(name, Scenario(name, "script", "no collision", ()))
    corridor = corridor_of(base, scenario.corridor_length_m)
    failed = [c for c in record.checks if not c["passed"]]
    assert record.checks and not failed, log + json.dumps(failed, indent=1)
    assert result.returncode == 0, log
    return record, read_evidence(Path(record.bag), corridor), log


@pytest.mark.slow
@pytest.mark.timeout(400)
def test_ride_through_faults_the_mission_completes(tmp_path: Path) -> None:
    record, ev, log = fly("ride_through", tmp_path)
    assert ev.final_mission_phase == "done", log
    assert not collisions(ev) and ev.metrics.contacts == 0, log
    for kind in ("freeze", "black", "blank"):
        (t0, t1), = record.windows("camera", kind)
        offsets = ev.vision_stamps()
        assert not np.any((offsets > t0 + 0.15) & (offsets < t1)), (kind, log)
        assert np.any((offsets > t1) & (offsets < t1 + 3.0)), (kind, log)
    assert [e["name"] for e in record.events if e["kind"] == "restarted"] == \
        ["vanishing_point_node"], log
    lost = record.proxy["vicon"]["forward lost"] / record.proxy["vicon"]["forward received"]
    assert 0.15 < lost < 0.25, log


@pytest.mark.slow
@pytest.mark.timeout(400)
def test_mocap_lost_the_controller_fails_safe_to_the_floor(tmp_path: Path) -> None:
    _record, ev, log = fly("mocap_lost", tmp_path)
    phases = [p for _t, p in ev.controller_phases]
    assert phases.count("failsafe") >= 2 and phases[-1] == "disarmed", (phases, log)
    first = phases.index("failsafe")
    assert phases[first + 1] == "hover", (phases, log)  # odometry back in the air
    assert ev.log.truth_position.values[-1, 2] - floor_z(ev) < 0.05, log
    assert not collisions(ev), log
    assert ev.final_mission_phase.startswith("failed"), log


@pytest.mark.slow
@pytest.mark.timeout(400)
def test_radio_lost_the_vehicle_descends_and_stays_disarmed(tmp_path: Path) -> None:
    record, ev, log = fly("radio_lost", tmp_path)
    assert len(record.windows("radio", "blackout")) == 1, log
    assert ev.figure("sim_node", "failsafes") >= 1, log
    assert ev.figure("sim_node", "armed") == 0.0, log
    assert ev.figure("sim_node", "dsm2 truncated") == \
        record.proxy["dsm2"]["forward truncated"] > 0, log  # the damaged burst, all counted
    phases = [p for _t, p in ev.controller_phases]
    assert "failsafe" not in phases, log  # odometry was fine
    # finding R5: the controller noticed the vehicle did not fly as commanded and stopped
    assert phases[-2:] == ["not_flying", "disarmed"], (phases, log)
    assert ev.final_mission_phase == f"failed: {MissionFailure.NOT_FLYING.value}", log
    assert ev.log.truth_position.values[-1, 2] - floor_z(ev) < 0.05, log
    assert not collisions(ev), log


@pytest.mark.slow
@pytest.mark.timeout(400)
def test_restarts_of_the_controller_and_the_radio_never_disarm_in_the_air(
        tmp_path: Path) -> None:
    """Finding R10: position_controller, then radio_bridge, SIGKILLed in the corridor."""
    record, ev, log = fly("restarts", tmp_path)
    assert sorted(e["name"] for e in record.events if e["kind"] == "restarted") == \
        ["position_controller", "radio_bridge"], log
    phases = [p for t, p in ev.controller_phases if t > record.kills[0]["t_s"]]
    assert phases[:2] == ["starting", "hover"], (phases, log)  # never "disarmed" in the air
    assert all(h <= 0.1 for _t, h in disarms(ev)) and not free_falls(ev), log
    assert ev.final_mission_phase in ("done", f"failed: {MissionFailure.NOT_FLYING.value}")


@pytest.mark.slow
@pytest.mark.timeout(400)
def test_mavlink_arming_refused_at_first_is_retried_before_the_climb(tmp_path: Path) -> None:
    """Finding R4: the sim's vehicle refuses the first three arm requests."""
    _record, ev, log = fly("arming_refused", tmp_path)
    assert ev.figure("sim_node", "mavlink arm_refused") == 3, log
    armed = next(t for t, text in ev.arming_reports if text == "armed")
    commands = ev.log.commands
    climb = commands.t_s[commands.values[:, 3] > 0.15][0]
    assert climb >= armed - 0.05, (climb, armed, log)
    assert ev.final_mission_phase == "done", log


@pytest.mark.slow
@pytest.mark.timeout(400)
def test_a_frozen_camera_is_reported_and_its_offsets_stop(tmp_path: Path) -> None:
    """Finding R8: the relay repeats the last good frame for 4 s, on time."""
    record, ev, log = fly("camera_frozen", tmp_path)
    (t0, t1), = record.windows("camera", "repeat")
    offsets = ev.vision_stamps()
    assert not np.any((offsets > t0 + 1.5) & (offsets < t1)), log  # quiet once frozen
    assert ev.figure_change("vanishing_point_node", "reason: frozen count", t0, t1) > 0, log
    assert ev.final_mission_phase == "done", log


@pytest.mark.slow
@pytest.mark.timeout(400)
def test_a_receiver_failsafe_on_the_ground_aborts_the_takeoff_and_it_is_flown_again(
        tmp_path: Path) -> None:
    """The radio cut while armed on the floor: the vehicle's receiver failsafe disarms it at
    once, and it refuses to re-arm at climb throttle. The controller aborts the takeoff that
    does not leave the ground, mission_node arms and takes off again, the mission completes."""
    script = tmp_path / "takeoff.yaml"
    script.write_text("- {target: radio, kind: blackout, phase: takeoff, after_s: 0.2, "
                      "duration_s: 0.6}\n")
    _record, ev, log = fly("takeoff_radio_cut", tmp_path / "out", str(script))
    phases = [p for _t, p in ev.controller_phases]
    first = phases.index("takeoff")
    assert phases[first:first + 4] == ["takeoff", "disarmed", "idle", "takeoff"], (phases, log)
    assert ev.figure("position_controller", "takeoff aborts count") == 1, log
    assert ev.final_mission_phase == "done", log
    assert not collisions(ev) and ev.metrics.contacts == 0, log


@pytest.mark.slow
@pytest.mark.timeout(400)
def test_vision_lost_without_mocap_brakes_descends_and_lands_in_place(tmp_path: Path) -> None:
    """Issue 15: the vision-only flight's camera black for good beyond the capture volume:
    no position source left; the failsafe brakes, descends level, disarms on the floor."""
    record, ev, log = fly("vision_lost", tmp_path)
    (t0, _t1), = record.windows("camera", "black")
    assert not np.any(ev.log.mocap_position.t_s > t0), log  # no mocap in the corridor
    phases = [(t, p) for t, p in ev.controller_phases if t > t0]
    assert [p for _t, p in phases] == ["failsafe", "disarmed"], (phases, log)
    start = phases[0][0]
    hold_end = start + record.thresholds["hold_s"]
    speed = np.linalg.norm(ev.log.truth_velocity.at(np.array([hold_end]))[0][:2])
    assert speed < 0.1, log  # braked to a stop within failsafe.hold_s
    end = ev.log.truth_position.values[-1]
    assert end[2] - floor_z(ev) < 0.05 and not collisions(ev), log
    assert ev.final_mission_phase.startswith("failed"), log
