"""The fault flight's harness without flying: how the graph is re-wired, when a flight
stops, the thresholds it records."""

from __future__ import annotations

import math
from pathlib import Path
from types import SimpleNamespace

import pytest

from uav_corridor.faults.scenarios import MOCAP_LOST, RADIO_LOST, RIDE_THROUGH
from uav_corridor.graph.runner import merged_parameters
from uav_corridor.graph.spec import load_graph
from uav_corridor.tools.flights.faults import (
    NOT_ARMED_S,
    FaultFlight,
    FaultFlightRecord,
    FlightOptions,
    _WatchState,
    failsafe_thresholds,
    fault_graph,
)
from uav_corridor.util.paths import config_dir

PROXY_PORTS = {"vicon": 40001, "dsm2": 40002, "mavlink": 40003}
LINKS = SimpleNamespace(
    proxy=SimpleNamespace(port=PROXY_PORTS.__getitem__),
    relay=SimpleNamespace(url="http://127.0.0.1:40004/stream.mjpg"),
    ports={"mocap": 41001, "dsm2_sim": 41002, "mavlink_sim": 41003, "video_sim": 41004})


def wired(scenario: object, tmp_path: Path, **options: object) -> dict[str, dict]:
    base = load_graph(config_dir() / "graphs" / "corridor_flight.yaml", config_dir())
    spec = fault_graph(base, scenario, FlightOptions(**options), tmp_path,  # type: ignore[arg-type]
                       LINKS)  # type: ignore[arg-type]
    return {e.name: {"restart": e.restart, **merged_parameters(e, spec.use_sim_time)}
            for e in spec.nodes}


def test_every_link_goes_through_the_proxy_or_the_relay(tmp_path: Path) -> None:
    nodes = wired(RIDE_THROUGH, tmp_path)
    sim = nodes["sim_node"]
    assert sim["vicon"]["port"] == 40001 and nodes["mocap_bridge"]["port"] == 41001
    assert nodes["radio_bridge"]["dsm2_port"] == 40002
    assert nodes["radio_bridge"]["mavlink_url"] == "udpout:127.0.0.1:40003"
    assert (sim["radio"]["dsm2_port"], sim["radio"]["mavlink_port"]) == (41002, 41003)
    assert sim["camera"]["video_port"] == 41004
    assert nodes["camera_node"]["source"] == LINKS.relay.url
    assert sim["real_time_factor"] == FlightOptions().max_real_time_factor == 0.7
    assert sim["lockstep"]["enabled"] is True
    assert nodes["vanishing_point_node"]["restart"] == "on-failure"
    assert nodes["mocap_bridge"]["restart"] == "never"  # only the killed node restarts
    assert nodes["radio_bridge"]["protocol"] == "dsm2"
    assert nodes["mission_node"]["plan"]["hover_start_s"] == RIDE_THROUGH.hover_s


def test_the_radio_option_overrides_the_scenarios(tmp_path: Path) -> None:
    assert wired(RADIO_LOST, tmp_path, radio="mavlink")["radio_bridge"]["protocol"] == \
        "mavlink"


def test_the_thresholds_are_the_ones_the_nodes_run_with(tmp_path: Path) -> None:
    base = load_graph(config_dir() / "graphs" / "corridor_flight.yaml", config_dir())
    spec = fault_graph(base, MOCAP_LOST, FlightOptions(), tmp_path, LINKS)  # type: ignore[arg-type]
    th = failsafe_thresholds(spec)
    assert th["odometry_timeout_s"] == 0.1 and th["hold_s"] == 1.0
    assert th["disarm_after_s"] == 8.0 and th["fc_failsafe_timeout_s"] == 0.2
    assert th["observer_max_gap_s"] == 0.5 and th["radio_command_timeout_s"] == 0.1


def test_the_watch_state_follows_arming_and_the_mission() -> None:
    state = _WatchState([])
    state.observe(1.0, None, "preflight")
    state.observe(2.0, False, "takeoff")
    assert not state.was_armed and state.disarmed_since_s is None  # not armed yet
    state.observe(3.0, True, "hover_start")
    state.observe(9.0, False, "hover_start")
    state.observe(9.5, False, "failed: the vehicle disarmed")
    assert state.was_armed and state.disarmed_since_s == 9.0 and state.finished_s == 9.5
    state.observe(10.0, True, "failed: x")
    assert state.disarmed_since_s is None and state.finished_s == 9.5


@pytest.fixture
def flight(tmp_path: Path) -> FaultFlight:
    return FaultFlight(RADIO_LOST, tmp_path)


def test_a_landed_flight_stops_once_every_fault_ended_and_it_settled(
        flight: FaultFlight) -> None:
    flight.record.applied = [{"end_s": 12.0}, {"end_s": math.inf}]
    state = _WatchState([], anchors={"": 0.0, "hover_start": 5.0}, was_armed=True,
                        disarmed_since_s=10.0)
    on_floor, in_air = (0.0, 0.0, 0.05), (0.0, 0.0, 0.5)
    settle = RADIO_LOST.settle_s
    assert flight._stop_reason(state, "corridor", 12.0 + settle - 0.1, on_floor) == ""
    assert flight._stop_reason(state, "corridor", 12.0 + settle, in_air) == ""
    assert flight._stop_reason(state, "corridor", 12.0 + settle, on_floor) == \
        "landed: disarmed on the floor"


def test_a_vehicle_that_never_armed_stops_the_flight_as_failed(flight: FaultFlight) -> None:
    state = _WatchState([], anchors={"": 0.0, "hover_start": 5.0})
    assert flight._stop_reason(state, "hover_start", 5.0 + NOT_ARMED_S - 0.1, None) == ""
    reason = flight._stop_reason(state, "hover_start", 5.0 + NOT_ARMED_S + 0.1, None)
    assert "never armed" in reason and flight.record.failure == reason


def test_the_record_round_trips_through_its_file(tmp_path: Path) -> None:
    record = FaultFlightRecord("x", str(tmp_path), "expected", applied=[
        {"target": "camera", "kind": "black", "start_s": 1.0, "end_s": 3.0}])
    record.write(tmp_path / "faults.json")
    again = FaultFlightRecord.read(tmp_path / "faults.json")
    assert again == record and again.windows("camera", "black") == [(1.0, 3.0)]


def test_a_landed_flight_waits_for_the_vehicle_after_the_mission_ended(
        flight: FaultFlight) -> None:
    """The mission may fail (not flying) while the vehicle still descends: the flight goes
    on until it rests disarmed on the floor, or gives up SETTLE_LIMIT settle times later."""
    from uav_corridor.tools.flights.faults import SETTLE_LIMIT

    flight.record.applied = [{"end_s": 12.0}]
    state = _WatchState([], anchors={"": 0.0, "hover_start": 5.0}, was_armed=True,
                        finished_s=10.0)
    settle, in_air = RADIO_LOST.settle_s, (0.0, 0.0, 0.5)
    assert flight._stop_reason(state, "failed: x", 12.0 + settle + 0.1, in_air) == ""
    state.disarmed_since_s = 13.0
    assert flight._stop_reason(state, "failed: x", 13.0 + settle, (0.0, 0.0, 0.05)) == \
        "landed: disarmed on the floor"
    state.disarmed_since_s = None
    assert flight._stop_reason(state, "failed: x", 12.0 + SETTLE_LIMIT * settle,
                               in_air) == "mission failed: x"
