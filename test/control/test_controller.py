"""The position controller core: phases, references, failsafes, and closed loops on a small
vehicle model (test/control/plant.py) for both laws."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from uav_corridor.common.corridor import CorridorGeometry
from uav_corridor.common.measurements import CorridorOffsetMeasurement
from uav_corridor.control.controller import (
    ControllerConfig,
    NotFlyingConfig,
    Phase,
    PositionController,
    State,
    StateError,
    TickReason,
    VehicleConfig,
)

from .plant import Plant

DT = 0.005  # 200 Hz
MASS, MAX_THRUST = 0.5, 12.0


def make(law: str = "pid", not_flying: bool = True, **mission) -> PositionController:
    cfg = ControllerConfig(law=law, vehicle=VehicleConfig(MASS, MAX_THRUST),
                           not_flying=NotFlyingConfig(enabled=not_flying))
    if mission:
        cfg = dataclasses.replace(cfg, mission=dataclasses.replace(cfg.mission, **mission))
    return PositionController(cfg, CorridorGeometry())


class Flight:
    """Controller + plant at 200 Hz with mocap-rate (100 Hz) odometry."""

    def __init__(self, ctrl: PositionController, plant: Plant) -> None:
        self.ctrl, self.plant, self.t, self.k = ctrl, plant, 0.0, 0
        self.log: list[tuple[float, str, np.ndarray, tuple | None]] = []
        self.odometry = True

    def run(self, duration_s: float) -> None:
        for _ in range(round(duration_s / DT)):
            if self.odometry and self.k % 2 == 0:
                self.ctrl.update_state(self.plant.state(self.t))
            r = self.ctrl.tick(self.t)
            assert r.command.is_finite()
            self.plant.step(r.command, DT)
            self.k += 1
            self.t = self.k * DT
            self.log.append((self.t, r.phase.value, self.plant.p.copy(),
                             r.setpoint.position_m if r.setpoint else None))

    def rms_to(self, point, t_from: float) -> float:
        e = [p - np.asarray(point) for t, _, p, _ in self.log if t >= t_from]
        return float(np.sqrt(np.mean(np.sum(np.square(e), axis=1))))


def airborne(law: str = "pid", mass_error: float = 1.0) -> Flight:
    f = Flight(make(law), Plant(MASS * mass_error, MAX_THRUST, position_m=(0.5, -0.3, 0.0)))
    f.run(0.05)
    assert f.ctrl.arm(True, f.t).ok
    assert f.ctrl.takeoff(f.t).ok and f.ctrl.phase is Phase.TAKEOFF
    f.run(6.0)
    assert f.ctrl.phase is Phase.HOVER
    return f


@pytest.mark.parametrize("law", ["pid", "sliding_mode"])
@pytest.mark.parametrize("mass_error", [1.0, 1.15])
def test_takeoff_and_hover(law: str, mass_error: float) -> None:
    f = airborne(law, mass_error)
    f.run(10.0)
    assert f.rms_to((0.5, -0.3, 1.0), f.t - 10.0) < 0.03


@pytest.mark.parametrize("law", ["pid", "sliding_mode"])
def test_waypoints_then_land(law: str) -> None:
    f = airborne(law)
    wps = [(1.5, -0.3, 1.0), (1.5, 0.7, 1.5), (0.5, 0.7, 1.2)]
    assert f.ctrl.follow_path(wps, f.t).ok
    visited = set()
    for _ in range(40):
        f.run(0.5)
        visited |= {i for i, w in enumerate(wps)
                    if np.linalg.norm(f.plant.p - w) < 0.05}
        if f.ctrl.phase is Phase.HOVER:
            break
    assert visited == {0, 1, 2}
    tracking = [np.linalg.norm(p - sp) for _, ph, p, sp in f.log if ph == "waypoints"]
    assert max(tracking) < 0.1
    assert f.ctrl.land(f.t).ok
    f.run(8.0)
    assert f.ctrl.phase is Phase.DISARMED
    assert f.plant.p[2] == 0.0 and f.log[-1][1] == "disarmed"


def test_goal_and_corridor() -> None:
    f = airborne()
    assert f.ctrl.goto((3.0, 0.5, 1.25), math.pi / 4, f.t).ok
    f.run(8.0)
    assert np.linalg.norm(f.plant.p - (3.0, 0.5, 1.25)) < 0.03
    assert f.plant.yaw == pytest.approx(math.pi / 4, abs=0.02)
    assert f.ctrl.follow_corridor(f.t).ok and f.ctrl.phase is Phase.CORRIDOR
    f.run(3.0)
    # vision says we are 0.2 half-widths left of the centre line: the controller steers by it
    f.ctrl.update_corridor_offset(CorridorOffsetMeasurement(f.t, 0.2, 0.0))
    p_before = f.plant.p.copy()
    for _ in range(40):
        f.ctrl.update_corridor_offset(CorridorOffsetMeasurement(f.t, 0.2, 0.0))
        f.run(0.01)
    assert f.plant.p[1] < p_before[1] - 1e-3  # pushed right by the vision offset
    f.run(40.0)
    assert f.ctrl.phase is Phase.HOVER
    assert f.plant.p[0] == pytest.approx(4.0 + 12.0 - 1.0, abs=0.05)
    assert abs(f.plant.yaw) < 0.02


def test_stale_odometry_failsafe_hold_descend_disarm() -> None:
    f = airborne()
    f.odometry = False
    t_loss = f.t
    f.run(0.2)
    assert f.ctrl.phase is Phase.FAILSAFE
    t_start = f.ctrl.failsafe_start_s
    assert t_start - t_loss == pytest.approx(f.ctrl.config.failsafe.odometry_timeout_s,
                                             abs=2 * DT)
    hover = f.ctrl.hover_thrust
    cmds = []
    for _ in range(int(9.0 / DT)):
        r = f.ctrl.tick(f.t)
        cmds.append((f.t - t_start, r.command))
        f.plant.step(r.command, DT)
        f.k += 1
        f.t = f.k * DT
    fs = f.ctrl.config.failsafe
    hold = [c for t, c in cmds if t < fs.hold_s]
    assert all(c.roll_rad == c.pitch_rad == c.yaw_rate_rad_s == 0.0 for c in hold)
    assert hold[0].thrust == pytest.approx(hover, rel=1e-6)
    descend = [c for t, c in cmds if fs.hold_s + 0.2 < t < fs.disarm_after_s - 0.2]
    assert all(c.armed and c.thrust < hold[0].thrust for c in descend)
    assert f.ctrl.phase is Phase.DISARMED and not cmds[-1][1].armed


def test_failsafe_recovers_when_odometry_returns() -> None:
    f = airborne()
    f.odometry = False
    f.run(1.5)  # longer than the level hold: the vehicle has started to descend
    assert f.ctrl.phase is Phase.FAILSAFE
    f.odometry = True
    f.run(0.02)
    assert f.ctrl.phase is Phase.HOVER
    z_back = f.plant.p[2]
    f.run(5.0)
    assert abs(f.plant.v).max() < 0.05
    assert f.plant.p[2] == pytest.approx(z_back, abs=0.05)  # hovers where it came back


def test_short_dropout_resumes_the_takeoff() -> None:
    f = Flight(make(), Plant(MASS, MAX_THRUST))
    f.run(0.05)
    f.ctrl.arm(True, f.t)
    f.ctrl.takeoff(f.t)
    f.run(1.0)
    f.odometry = False
    f.run(0.3)
    assert f.ctrl.phase is Phase.FAILSAFE
    f.odometry = True
    f.run(0.02)
    assert f.ctrl.phase is Phase.TAKEOFF  # the dropout is over: carry on climbing
    f.run(6.0)
    assert f.ctrl.phase is Phase.HOVER and f.plant.p[2] == pytest.approx(1.0, abs=0.03)


def test_future_stamped_odometry_is_not_fresh() -> None:
    f = airborne()
    f.odometry = False
    f.ctrl.update_state(State.from_arrays(2.0**31, (0.5, -0.3, 1.0), (0, 0, 0), (0, 0, 0, 1)))
    f.run(0.05)
    assert f.ctrl.phase is Phase.FAILSAFE  # a broken clock never keeps the vehicle "fresh"


@pytest.mark.parametrize("lead_s, fresh", [(0.0, True), (0.15, True), (0.45, True),
                                            (0.55, False), (-0.09, True), (-0.11, False)])
def test_odometry_ahead_of_a_late_clock_is_fresh_up_to_the_lead_limit(
        lead_s: float, fresh: bool) -> None:
    """A /clock that arrives late (a starved subscriber in a loaded container) puts fresh
    odometry ahead of the node clock: no failsafe for that; beyond max_odometry_lead_s
    (0.5 s) it is a broken clock; older than odometry_timeout_s (0.1 s) it is stale."""
    ctrl = make()
    ctrl.update_state(State.from_arrays(10.0 + lead_s, (0, 0, 1.0), (0, 0, 0), (0, 0, 0, 1)))
    assert ctrl.odometry_fresh(10.0) is fresh


def test_non_finite_inputs_are_refused() -> None:
    with pytest.raises(StateError, match="non-finite"):
        State.from_arrays(0.0, (0, math.nan, 0), (0, 0, 0), (0, 0, 0, 1))
    ctrl = make()
    with pytest.raises(StateError, match="not finite"):
        ctrl.update_corridor_offset(CorridorOffsetMeasurement(0.0, math.inf, 0.0))


def test_non_finite_command_gives_the_safe_command() -> None:
    f = airborne()
    f.ctrl.law.integral[2] = math.nan  # a corrupted internal state
    r = f.ctrl.tick(f.t)
    assert r.command.is_finite() and r.phase is Phase.FAILSAFE
    assert r.command.roll_rad == 0.0 and r.command.armed


@pytest.mark.parametrize(("action", "phase_needed"), [
    ("takeoff", "arm first"), ("follow_corridor", "phase is starting"),
    ("land", "phase is starting"),
])
def test_requests_refused_in_the_wrong_phase(action: str, phase_needed: str) -> None:
    ctrl = make()
    reply = getattr(ctrl, action)(0.0)
    assert not reply.ok and phase_needed in reply.message


def test_takeoff_waits_at_idle_after_arming() -> None:
    ctrl = make()
    ctrl.update_state(State.from_arrays(1.0, (0, 0, 0), (0, 0, 0), (0, 0, 0, 1)))
    ctrl.arm(True, 1.0)
    reply = ctrl.takeoff(1.05)
    assert reply.ok and "in 0.45 s (arming)" in reply.message
    assert ctrl.tick(1.2).command.thrust == 0.0  # the FC arms only at low throttle
    assert ctrl.tick(1.45).command.armed
    ctrl.update_state(State.from_arrays(1.5, (0, 0, 0), (0, 0, 0), (0, 0, 0, 1)))
    assert ctrl.tick(1.55).command.thrust > 0.3  # climbing


@pytest.mark.parametrize("climb_speed, lifted_m, aborted", [
    (0.5, 0.0, True),     # never left the floor: the FC did not arm
    (0.5, 0.09, True),    # a hop is not a climb
    (0.5, 0.12, False),
    (0.05, 0.06, False),  # a slow climb: half the reference's 0.1 m by the check is enough
    (0.05, 0.04, True),
])
def test_a_takeoff_that_does_not_leave_the_ground_is_aborted(
        climb_speed: float, lifted_m: float, aborted: bool) -> None:
    # the check itself (the not-flying check, on by default, aborts sooner: below)
    ctrl = make(climb_speed_m_s=climb_speed, arm_settle_s=0.5, takeoff_check_s=2.0,
                not_flying=False)
    ctrl.update_state(State.from_arrays(0.0, (1, 0, 0), (0, 0, 0), (0, 0, 0, 1)))
    assert ctrl.arm(True, 0.0).ok and ctrl.takeoff(0.0).ok
    t, reasons = 0.0, set()
    while t < 2.6:  # the climb starts at 0.5 s, the check is at 2.5 s
        z = lifted_m if t > 1.0 else 0.0
        ctrl.update_state(State.from_arrays(t, (1, 0, z), (0, 0, 0), (0, 0, 0, 1)))
        reasons.add(ctrl.tick(t).reason)
        if t < 2.49:
            assert ctrl.phase is Phase.TAKEOFF
        t += DT
    assert (ctrl.phase is Phase.DISARMED) is aborted
    assert ctrl.takeoff_aborts == int(aborted)
    if aborted:
        assert TickReason.TAKEOFF_ABORTED in reasons
        assert not ctrl.tick(t).command.armed  # stays disarmed: arming again is the caller's


def test_arming_needs_fresh_odometry() -> None:
    ctrl = make()
    assert "no fresh odometry" in ctrl.arm(True, 0.0).message
    ctrl.update_state(State.from_arrays(1.0, (0, 0, 0), (0, 0, 0), (0, 0, 0, 1)))
    assert not ctrl.arm(True, 1.5).ok  # 0.5 s old
    assert ctrl.arm(True, 1.05).ok and ctrl.phase is Phase.IDLE
    r = ctrl.tick(1.06)
    assert r.command.armed and r.command.thrust == 0.0 and r.command.stamp_s == 1.0
    assert ctrl.arm(False, 1.07).ok and not ctrl.tick(1.08).command.armed


def test_impossible_vehicle_is_rejected() -> None:
    cfg = ControllerConfig(vehicle=VehicleConfig(mass_kg=2.0, max_thrust_n=15.0))
    with pytest.raises(ValueError, match="cannot lift"):
        PositionController(cfg, CorridorGeometry())
