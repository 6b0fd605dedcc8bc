"""The outcome checks on hand-made flights: each one passes the outcome it expects and
fails the ones it must catch."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uav_corridor.common.corridor import CorridorGeometry
from uav_corridor.mission.flightlog import FlightLog, PhaseSpan, Series
from uav_corridor.mission.metrics import compute_metrics
from uav_corridor.tools.flights.evidence import DiagnosticSample, FlightEvidence
from uav_corridor.tools.flights.faults import FaultFlightRecord
from uav_corridor.tools.flights.outcomes import (
    camera_fault,
    collisions,
    controller_failsafe,
    dropout_rides_through,
    evaluate,
    floor_contacts,
    largest_gap_s,
    no_other_failsafe,
    random_loss,
    receiver_failsafe,
)

CORRIDOR = CorridorGeometry((4.0, 0.0, 1.25), 0.0, 4.0, 2.0, 2.5)
T = np.arange(0.0, 30.0, 0.01)


def flight(z: np.ndarray | None = None, phases: list[tuple[float, str]] | None = None,
           contacts: tuple = (), offsets: np.ndarray | None = None,
           images: np.ndarray | None = None, commands: np.ndarray | None = None,
           sim: list[tuple[float, dict[str, str], str]] | None = None) -> FlightEvidence:
    """A hover at x = 5 m (inside the corridor) unless told otherwise."""
    z = np.full(len(T), 1.25) if z is None else z
    truth = Series(T, np.column_stack([np.full(len(T), 5.0), np.zeros(len(T)), z]))
    velocity = Series(T, np.column_stack([np.zeros((len(T), 2)), np.gradient(z, T)]))
    offsets = np.arange(0.0, 30.0, 1 / 15) if offsets is None else offsets
    log = FlightLog(
        CORRIDOR, truth, velocity, setpoint_position=truth,
        vision_offsets=Series(offsets, np.zeros((len(offsets), 2))),
        commands=Series(T, commands if commands is not None else np.tile(
            [0.0, 0.0, 0.0, 0.49, 1.0], (len(T), 1))),
        phases=(PhaseSpan("hover_start", 0.0, 10.0), PhaseSpan("corridor", 10.0, 30.0)),
        contacts=contacts)
    quats = Series(T, np.tile([0.0, 0.0, 0.0, 1.0], (len(T), 1)))
    samples = tuple(DiagnosticSample(t, 0, message, values)
                    for t, values, message in (sim or []))
    images = np.arange(0.0, 30.0, 1 / 15) if images is None else images
    return FlightEvidence(log, compute_metrics(log), quats,
                          tuple(phases or [(0.0, "hover"), (10.0, "corridor")]),
                          ((0.0, "hover_start"), (10.0, "corridor")),
                          {"sim_node": samples}, images, images)


def record(**kwargs: object) -> FaultFlightRecord:
    return FaultFlightRecord("test", "/tmp", "", thresholds={
        "odometry_timeout_s": 0.1, "hold_s": 1.0, "descent_thrust_ratio": 0.92,
        "fc_failsafe_timeout_s": 0.2}, **kwargs)  # type: ignore[arg-type]


@pytest.mark.parametrize("phases, passed", [
    ([(0.0, "hover")], True),  # no failsafe at all
    ([(0.0, "hover"), (5.1, "failsafe"), (5.35, "hover")], True),
    ([(0.0, "hover"), (5.1, "failsafe"), (6.5, "hover")], False),  # longer than hold_s
    ([(0.0, "hover"), (5.1, "failsafe"), (5.35, "corridor")], False),  # not the same phase
])
def test_a_short_dropout_is_ridden_through_or_not(phases: list, passed: bool) -> None:
    assert dropout_rides_through(record(), flight(phases=phases), 5.0, 5.3).passed is passed


def test_failsafes_outside_the_allowed_windows_are_caught() -> None:
    ev = flight(phases=[(0.0, "hover"), (5.1, "failsafe"), (5.3, "hover"),
                        (20.0, "failsafe"), (20.2, "corridor")])
    assert no_other_failsafe(ev, [(5.0, 6.3), (19.9, 21.0)]).passed
    check = no_other_failsafe(ev, [(5.0, 6.3)])
    assert not check.passed and "20.00" in check.measured


def test_contacts_are_told_apart_by_where_they_are() -> None:
    ev = flight(contacts=((3.0, (5.0, 0.0, 0.0)), (9.0, (5.0, 0.99, 1.2))))
    assert collisions(ev) == [(9.0, (5.0, 0.99, 1.2))]
    assert floor_contacts(ev) == [3.0] and floor_contacts(ev, 4.0) == []


def test_a_camera_fault_needs_silence_inside_and_offsets_after() -> None:
    offsets = np.arange(0.0, 30.0, 1 / 15)
    silent = offsets[(offsets < 12.1) | (offsets > 14.0)]
    ok = camera_fault(record(), flight(offsets=silent), "black", 12.0, 14.0)
    assert not ok.passed  # no 'too few segments' counted by vanishing_point_node
    assert "offsets 0" in ok.measured
    images = offsets[(offsets < 12.0) | (offsets > 14.0)]
    freeze = camera_fault(record(), flight(offsets=silent, images=images), "freeze", 12.0,
                          14.0)
    assert freeze.passed, freeze.measured
    leaky = camera_fault(record(), flight(images=images), "freeze", 12.0, 14.0)
    assert not leaky.passed  # offsets inside the window
    never_back = camera_fault(record(), flight(offsets=offsets[offsets < 12.1],
                                               images=images), "freeze", 12.0, 14.0)
    assert not never_back.passed and "inf" in never_back.measured


def test_the_controller_failsafe_is_judged_on_its_commands_and_the_descent() -> None:
    commands = np.tile([0.0, 0.0, 0.0, 0.49, 1.0], (len(T), 1))
    hold, down = (T >= 5.1) & (T < 6.1), T >= 6.1
    commands[hold, 3] = 0.5
    commands[down, 3] = 0.5 * 0.92
    z = np.where(T < 6.1, 1.25, np.maximum(1.25 - 0.4 * (T - 6.1) ** 2, 0.02))
    phases = [(0.0, "hover"), (5.1, "failsafe"), (13.1, "disarmed")]
    checks = controller_failsafe(record(), flight(z, phases, commands=commands), 5.0, math.inf)
    assert all(c.passed for c in checks), [c.measured for c in checks]
    tilted = commands.copy()
    tilted[down, 1] = 0.2  # pitching during the failsafe
    assert not controller_failsafe(record(), flight(z, phases, commands=tilted), 5.0,
                                   math.inf)[1].passed
    late = [(0.0, "hover"), (5.5, "failsafe"), (13.5, "disarmed")]
    assert not controller_failsafe(record(), flight(z, late, commands=commands), 5.0,
                                   math.inf)[0].passed


def test_the_receiver_failsafe_needs_the_sim_to_report_it() -> None:
    z = np.where(T < 5.3, 1.25, np.maximum(1.25 - 0.5 * (T - 5.3) ** 2, 0.015))
    contacts = ((6.9, (5.0, 0.0, 0.0)),)
    sim = [(4.0, {"failsafes": "0", "armed": "True", "dsm2 commands": "100"}, "running"),
           (6.0, {"failsafes": "1", "armed": "True", "dsm2 commands": "120"},
            "radio failsafe"),
           (8.0, {"failsafes": "1", "armed": "False", "dsm2 commands": "120"}, "running"),
           (12.0, {"failsafes": "1", "armed": "False", "dsm2 commands": "300"}, "running")]
    checks = receiver_failsafe(record(radio="dsm2"), flight(z, contacts=contacts, sim=sim),
                               5.0, 11.0)
    assert all(c.passed for c in checks), [c.measured for c in checks]
    rearmed = [*sim[:-1], (12.0, {"failsafes": "1", "armed": "True",
                                  "dsm2 commands": "300"}, "running")]
    assert not receiver_failsafe(record(radio="dsm2"), flight(z, contacts=contacts,
                                                              sim=rearmed), 5.0, 11.0)[2].passed


@pytest.mark.parametrize("lost, received, passed", [(200, 1000, True), (240, 1000, True),
                                                    (300, 1000, False), (20, 100, False)])
def test_random_loss_must_match_its_probability(lost: int, received: int,
                                                passed: bool) -> None:
    rec = record(proxy={"vicon": {"forward lost": lost, "forward received": received}})
    assert random_loss(rec, "vicon", "forward", 0.2).passed is passed


def test_largest_gap_counts_the_window_edges() -> None:
    stamps = np.array([0.0, 0.1, 0.2, 0.9, 1.0])
    assert largest_gap_s(stamps, 0.0, 1.0) == pytest.approx(0.7)
    assert largest_gap_s(np.array([]), 2.0, 3.5) == pytest.approx(1.5)


def test_a_script_flight_gets_the_common_checks() -> None:
    names = [c.name for c in evaluate(record(), flight())]
    assert names == ["no wall or ceiling contact", "no floor contact while flying",
                     "never a disarm in the air"]
