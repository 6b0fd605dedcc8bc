"""The controller's safety findings on the small vehicle model: a start in the air hovers
(R10), arming confirmed before the climb (R4), a vehicle that does not fly as commanded is
not commanded any further (R5) - and none of these fire in ordinary flight."""

from __future__ import annotations

import numpy as np
import pytest

from uav_corridor.common.command import AttitudeThrustCommand
from uav_corridor.control.arming import VehicleArming
from uav_corridor.control.controller import NotFlyingCause, Phase, State, TickReason
from uav_corridor.control.not_flying import _kernel_integral

from .plant import Plant
from .test_controller import DT, MASS, MAX_THRUST, Flight, airborne, make


class Failing(Flight):
    """A flight whose vehicle stops obeying at some point: `motors` "off" (disarmed by
    itself), "failsafe" (its receiver flies a level 0.9 x hover descent) or "on"."""

    motors = "on"

    def run(self, duration_s: float) -> None:
        for _ in range(round(duration_s / DT)):
            if self.odometry and self.k % 2 == 0:
                self.ctrl.update_state(self.plant.state(self.t))
            r = self.ctrl.tick(self.t)
            cmd = r.command or AttitudeThrustCommand.disarmed(self.t)
            if self.motors == "off":
                cmd = AttitudeThrustCommand.disarmed(self.t)
            elif self.motors == "failsafe":
                hover = MASS * 9.81 / MAX_THRUST
                cmd = AttitudeThrustCommand(self.t, 0.0, 0.0, 0.0, 0.9 * hover, True)
            self.plant.step(cmd, DT)
            self.k += 1
            self.t = self.k * DT
            self.log.append((self.t, r.phase.value, self.plant.p.copy(), r.reason))


def failing_in_hover() -> Failing:
    f = Failing(make(), Plant(MASS, MAX_THRUST, position_m=(0.5, -0.3, 0.0)))
    f.run(0.05)
    assert f.ctrl.arm(True, f.t).ok and f.ctrl.takeoff(f.t).ok
    f.run(6.0)
    assert f.ctrl.phase is Phase.HOVER
    return f


# --- R10: a start in the air -------------------------------------------------------------------

def test_nothing_is_commanded_before_fresh_odometry() -> None:
    ctrl = make()
    r = ctrl.tick(0.0)
    assert r.command is None and r.phase is Phase.STARTING and r.reason is TickReason.STARTING
    assert not ctrl.arm(True, 0.0).ok


@pytest.mark.parametrize("z, vz, phase", [
    (0.0, 0.0, Phase.DISARMED),      # on the floor: an ordinary start
    (1.2, -0.2, Phase.HOVER),        # a restart in flight (sinking in radio_bridge's failsafe)
    (0.05, -0.5, Phase.HOVER),       # low but still moving: in the air
    (0.02, 0.3, Phase.DISARMED),     # resting on the floor, the estimate still settling
])
def test_the_first_fresh_odometry_decides_between_disarmed_and_hover(
        z: float, vz: float, phase: Phase) -> None:
    ctrl = make()
    ctrl.update_state(State.from_arrays(1.0, (2.0, 0.5, z), (0, 0, vz), (0, 0, 0, 1)))
    r = ctrl.tick(1.01)
    assert ctrl.phase is phase
    if phase is Phase.HOVER:
        assert r.reason is TickReason.RESUMED_IN_FLIGHT and ctrl.resumed_in_flight == 1
        assert r.command is not None and r.command.armed
        assert r.setpoint is not None and r.setpoint.position_m == (2.0, 0.5, z)
    else:
        assert r.command is not None and not r.command.armed and ctrl.resumed_in_flight == 0


def test_a_restart_in_the_air_holds_the_vehicle_where_it_is() -> None:
    plant = Plant(MASS, MAX_THRUST, position_m=(1.0, 0.0, 1.1))
    plant.v[:] = (0.1, 0.0, -0.3)  # descending, as radio_bridge's failsafe lets it
    f = Flight(make(), plant)
    f.run(6.0)
    assert f.ctrl.phase is Phase.HOVER
    lowest = min(p[2] for _t, _ph, p, _sp in f.log)
    assert lowest > 0.9 and np.linalg.norm(f.plant.p - (1.0, 0.0, 1.1)) < 0.05


def test_resume_in_flight_can_be_turned_off() -> None:
    import dataclasses

    ctrl = make()
    ctrl.config = dataclasses.replace(ctrl.config, failsafe=dataclasses.replace(
        ctrl.config.failsafe, resume_in_flight=False))
    ctrl.update_state(State.from_arrays(1.0, (0, 0, 1.2), (0, 0, 0), (0, 0, 0, 1)))
    assert not ctrl.tick(1.01).command.armed and ctrl.phase is Phase.DISARMED


# --- R4: the vehicle reports armed before the climb ----------------------------------------------

def armed_on_reporting_link(report: VehicleArming | None) -> object:
    ctrl = make(arm_settle_s=0.5, arm_confirm_timeout_s=3.0)
    state = State.from_arrays(0.0, (0, 0, 0), (0, 0, 0), (0, 0, 0, 1))
    ctrl.update_state(state)
    if report is not None:
        ctrl.update_vehicle_arming(report, 0.0)
    assert ctrl.arm(True, 0.0).ok and ctrl.takeoff(0.0).ok
    return ctrl


def ticks(ctrl, t0: float, t1: float, reports: dict[float, VehicleArming] | None = None
          ) -> list:
    out, t = [], t0
    while t < t1:
        for when, report in (reports or {}).items():
            if abs(t - when) < DT / 2:
                ctrl.update_vehicle_arming(report, t)
        ctrl.update_state(State.from_arrays(t, (0, 0, 0), (0, 0, 0), (0, 0, 0, 1)))
        out.append(ctrl.tick(t))
        t = round(t + DT, 6)
    return out


def test_without_feedback_the_climb_starts_after_the_settle_time() -> None:
    ctrl = armed_on_reporting_link(VehicleArming.NO_FEEDBACK)
    results = ticks(ctrl, 0.0, 0.6)
    assert results[-1].command.thrust > 0.3 and results[-1].reason is TickReason.FLYING


def test_the_climb_waits_for_the_vehicle_to_report_armed() -> None:
    ctrl = armed_on_reporting_link(VehicleArming.DISARMED)
    waiting = ticks(ctrl, 0.0, 1.5, {0.1: VehicleArming.ARMING})
    assert all(r.command.thrust == 0.0 and r.command.armed for r in waiting)
    assert waiting[-1].reason is TickReason.WAITING_FOR_ARMED
    climbing = ticks(ctrl, 1.5, 2.0, {1.5: VehicleArming.ARMED})
    assert climbing[-1].command.thrust > 0.3 and ctrl.phase is Phase.TAKEOFF
    # the climb starts when the report came: the takeoff check counts from there
    assert ctrl.takeoff_guard.start_s == pytest.approx(1.5)


def test_an_armed_report_from_before_the_arm_does_not_count() -> None:
    ctrl = make(arm_settle_s=0.5)
    ctrl.update_state(State.from_arrays(0.0, (0, 0, 0), (0, 0, 0), (0, 0, 0, 1)))
    ctrl.update_vehicle_arming(VehicleArming.ARMED, 0.0)  # stale: from a flight before
    assert ctrl.arm(True, 0.01).ok and ctrl.takeoff(0.01).ok
    assert ticks(ctrl, 0.01, 1.0)[-1].reason is TickReason.WAITING_FOR_ARMED


@pytest.mark.parametrize("reports", [{0.8: VehicleArming.REFUSED}, {}])
def test_a_refused_or_unconfirmed_arm_aborts_the_takeoff(reports: dict) -> None:
    ctrl = armed_on_reporting_link(VehicleArming.DISARMED)
    results = ticks(ctrl, 0.0, 3.5, reports)
    assert ctrl.phase is Phase.DISARMED and ctrl.takeoff_aborts == 1
    assert TickReason.ARM_NOT_CONFIRMED in {r.reason for r in results}
    assert not results[-1].command.armed
    aborted_at = next(i for i, r in enumerate(results) if r.reason.aborts_takeoff) * DT
    assert aborted_at == pytest.approx(0.8 if reports else 3.0, abs=2 * DT)


# --- R5: commanded to fly, not flying ------------------------------------------------------------

@pytest.mark.parametrize("motors, cause, within_s", [
    ("off", NotFlyingCause.DESCENT, 0.4),        # disarmed in the air: it falls
    ("failsafe", NotFlyingCause.DESCENT, 1.2),   # its receiver failsafe: a 0.1 g descent
])
def test_a_vehicle_that_stops_obeying_in_the_air_is_not_commanded_further(
        motors: str, cause: NotFlyingCause, within_s: float) -> None:
    f = failing_in_hover()
    f.motors, t_fail = motors, f.t
    f.run(4.0)
    stopped = [t for t, phase, _p, _r in f.log if phase == "not_flying"]
    assert stopped and stopped[0] - t_fail < within_s, stopped[:1]
    assert f.ctrl.not_flying_cause is cause and f.ctrl.not_flying_stops == 1
    assert f.ctrl.phase is Phase.DISARMED  # down on the floor: no more flight commanded
    reasons = [r for _t, _ph, _p, r in f.log]
    assert reasons[-1] is TickReason.DISARMED and TickReason.NOT_FLYING_DISARMED in reasons
    assert not f.ctrl.follow_corridor(f.t).ok  # nothing flies again without arming


def test_a_vehicle_on_the_floor_under_climb_thrust_is_disarmed_at_once() -> None:
    f = failing_in_hover()
    f.plant.p[2], f.plant.v[:] = 0.0, 0.0  # it fell and now rests on the floor
    f.motors = "off"
    t_fail = f.t
    f.run(1.0)
    phases = [(t, ph) for t, ph, _p, _r in f.log if t > t_fail]
    first = next(t for t, ph in phases if ph == "not_flying")
    assert first - t_fail < 0.5
    assert f.ctrl.not_flying_cause is NotFlyingCause.NO_CLIMB
    assert f.ctrl.phase is Phase.DISARMED
    # the operator (or the mission's policy) may arm again: the controller never does
    assert f.ctrl.arm(True, f.t).ok and f.ctrl.phase is Phase.IDLE


def test_a_report_of_the_vehicle_disarming_in_flight_stops_it_too() -> None:
    f = failing_in_hover()
    f.ctrl.update_vehicle_arming(VehicleArming.ARMED, f.t)
    f.run(0.5)
    assert f.ctrl.phase is Phase.HOVER
    f.ctrl.update_vehicle_arming(VehicleArming.DISARMED, f.t)
    f.run(0.02)
    assert f.ctrl.phase is Phase.NOT_FLYING
    assert f.ctrl.not_flying_cause is NotFlyingCause.VEHICLE_DISARMED


@pytest.mark.parametrize("law", ["pid", "sliding_mode"])
@pytest.mark.parametrize("mass_error", [0.85, 1.0, 1.2])
def test_ordinary_flight_never_trips_the_not_flying_check(law: str, mass_error: float
                                                         ) -> None:
    """Takeoff, hover, a path with corners, a mocap dropout longer than the hold and its
    recovery, a landing: with 1 mm position noise and 20 ms of odometry delay."""
    rng = np.random.default_rng(3)

    class Noisy(Flight):
        def run(self, duration_s: float) -> None:
            for _ in range(round(duration_s / DT)):
                if self.odometry and self.k % 2 == 0 and self.t >= 0.02:
                    s = self.plant.state(self.t - 0.02)
                    self.ctrl.update_state(State(s.stamp_s, tuple(
                        np.asarray(s.position_m) + rng.normal(0, 0.001, 3)), s.velocity_m_s,
                        s.yaw_rad))
                r = self.ctrl.tick(self.t)
                self.plant.step(r.command or AttitudeThrustCommand.disarmed(self.t), DT)
                self.k += 1
                self.t = self.k * DT
                self.log.append((self.t, r.phase.value, self.plant.p.copy(), None))

    f = Noisy(make(law), Plant(MASS * mass_error, MAX_THRUST, position_m=(0.5, -0.3, 0.0)))
    f.run(0.1)
    assert f.ctrl.arm(True, f.t).ok and f.ctrl.takeoff(f.t).ok
    f.run(8.0)
    assert f.ctrl.follow_path([(1.5, -0.3, 1.0), (1.5, 0.7, 1.5), (0.5, 0.7, 0.6)], f.t).ok
    f.run(12.0)
    f.odometry = False
    f.run(1.6)
    f.odometry = True
    f.run(4.0)
    assert f.ctrl.land(f.t).ok
    f.run(8.0)
    assert f.ctrl.not_flying_stops == 0 and f.ctrl.phase is Phase.DISARMED
    assert "failsafe" in {ph for _t, ph, _p, _sp in f.log}


def test_the_kernel_weights_integrate_to_the_half_window_squared() -> None:
    assert _kernel_integral(0.0, 1.0, 0.0, 0.5, 1.0) == pytest.approx(0.25)
    assert _kernel_integral(0.2, 0.4, 0.0, 0.5, 1.0) == pytest.approx((0.16 - 0.04) / 2)
    assert _kernel_integral(-1.0, 0.0, 0.0, 0.5, 1.0) == 0.0
    # a constant acceleration a: z0 - 2 z1 + z2 = a h^2, the kernel sum says the same
    assert airborne().ctrl.not_flying.last.deficit_m_s2 == pytest.approx(0.0, abs=1.0)
