"""Timed faults and the clocks they run on."""

from __future__ import annotations

import math

import pytest

from uav_corridor.faults.schedule import (
    DATAGRAM_FAULTS,
    FRAME_FAULTS,
    Fault,
    FaultSchedule,
    FaultScriptError,
    SimClock,
    WallClock,
)


@pytest.mark.parametrize("t_s, active", [(0.99, False), (1.0, True), (1.29, True),
                                         (1.3, False), (5.0, False)])
def test_a_fault_is_active_over_its_half_open_window(t_s: float, active: bool) -> None:
    assert Fault("blackout", 1.0, 0.3).active(t_s) is active


def test_an_endless_fault_lasts_to_the_end() -> None:
    fault = Fault("loss", 0.0, probability=0.2)
    assert math.isinf(fault.end_s) and fault.active(1e9) and not fault.active(-1e-9)


@pytest.mark.parametrize("direction, forward, reply", [("both", True, True),
                                                        ("forward", True, False),
                                                        ("reply", False, True)])
def test_direction_selects_the_datagrams_a_fault_acts_on(direction: str, forward: bool,
                                                         reply: bool) -> None:
    fault = Fault("loss", 0.0, 1.0, direction=direction)
    assert fault.applies(0.5, "forward") is forward
    assert fault.applies(0.5, "reply") is reply


@pytest.mark.parametrize("kwargs, match", [
    ({"kind": "explode", "start_s": 0.0}, "unknown fault 'explode'"),
    ({"kind": "loss", "start_s": math.nan}, "start_s must be finite"),
    ({"kind": "loss", "start_s": 0.0, "duration_s": 0.0}, "duration_s must be > 0"),
    ({"kind": "loss", "start_s": 0.0, "duration_s": math.nan}, "duration_s must be > 0"),
    ({"kind": "loss", "start_s": 0.0, "probability": 1.5}, r"probability must be in \[0, 1\]"),
    ({"kind": "corrupt", "start_s": 0.0, "flips": 0}, "flips must be in 1..65507"),
    ({"kind": "reorder", "start_s": 0.0, "hold": 5000}, "hold in 1..1000"),
    ({"kind": "loss", "start_s": 0.0, "direction": "sideways"}, "direction must be one of"),
])
def test_invalid_faults_are_refused_with_the_reason(kwargs: dict, match: str) -> None:
    with pytest.raises(FaultScriptError, match=match):
        Fault(**kwargs)


def test_frame_and_datagram_faults_are_told_apart() -> None:
    assert all(Fault(k, 0.0).is_frame_fault for k in FRAME_FAULTS)
    assert not any(Fault(k, 0.0).is_frame_fault for k in DATAGRAM_FAULTS)


def test_schedule_reports_the_faults_active_at_a_time_in_order_added() -> None:
    schedule = FaultSchedule([Fault("loss", 0.0, probability=0.2)])
    schedule.add(Fault("blackout", 2.0, 1.0))
    schedule.extend([Fault("duplicate", 2.5, 1.0, direction="reply")])
    assert [f.kind for f in schedule.active(1.0)] == ["loss"]
    assert [f.kind for f in schedule.active(2.6)] == ["loss", "blackout"]
    assert [f.kind for f in schedule.active(2.6, "reply")] == ["loss", "blackout",
                                                                "duplicate"]
    assert len(schedule.faults) == 3


def test_sim_clock_keeps_the_newest_time_and_never_goes_back_until_reset() -> None:
    clock = SimClock()
    assert clock() == -math.inf
    clock.observe(3.0)
    clock.observe(2.0)  # a late datagram
    assert clock.now() == 3.0
    clock.reset()
    clock.observe(0.5)
    assert clock() == 0.5


def test_wall_clock_counts_from_its_creation() -> None:
    ticks = iter([100.0, 100.25, 101.0])
    clock = WallClock(lambda: next(ticks))
    assert clock() == 0.25 and clock.now() == 1.0
