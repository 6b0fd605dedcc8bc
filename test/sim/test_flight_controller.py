"""Onboard flight controller: arming rules, radio failsafe, attitude/rate control signs."""

from __future__ import annotations

from dataclasses import replace

import pytest

from uav_corridor.common.command import AttitudeThrustCommand
from uav_corridor.common.platform import load_platform
from uav_corridor.sim.fastmath import quat_from_euler_zyx
from uav_corridor.sim.flight_controller import FlightController, FlightControllerConfig
from uav_corridor.sim.mixer import Mixer, rotor_layout
from uav_corridor.sim.radio import RadioCommand

LEVEL = (0.0, 0.0, 0.0, 1.0)
STILL = (0.0, 0.0, 0.0)
DT = 0.002


def make_fc(frame: str = "quad_plus", **config: object) -> FlightController:
    platform = load_platform("micro_quad").with_frame(frame)
    mixer = Mixer(rotor_layout(frame, platform.arm_length_m),
                  platform.torque_coefficient_n_m_s2 / platform.thrust_coefficient_n_s2)
    return FlightController(platform, mixer, replace(FlightControllerConfig(), **config), DT)


def radio(t: float, thrust: float = 0.0, armed: bool = True, roll: float = 0.0,
          pitch: float = 0.0, yaw_rate: float = 0.0, heading: float | None = None
          ) -> RadioCommand:
    return RadioCommand(AttitudeThrustCommand(t, roll, pitch, yaw_rate, thrust, armed), "test",
                        heading)


def collective_n(fc: FlightController, speeds: list[float]) -> float:
    return sum(fc.platform.thrust_coefficient_n_s2 * w * w for w in speeds)


def test_disarmed_until_armed_at_low_throttle() -> None:
    fc = make_fc()
    assert fc.update(0.0, LEVEL, STILL) == [0.0] * 4
    fc.receive(radio(0.0, thrust=0.5))  # arm switch on, throttle high: refused
    assert fc.update(0.0, LEVEL, STILL) == [0.0] * 4 and not fc.armed
    fc.receive(radio(0.01, thrust=0.05))  # throttle low: arms, rotors at idle
    speeds = fc.update(0.01, LEVEL, STILL)
    assert fc.armed and fc.arm_count == 1
    idle = fc.config.idle_speed_ratio * fc.platform.max_rotor_speed_rad_s
    assert all(w >= idle - 1e-9 for w in speeds)
    fc.receive(radio(0.02, thrust=0.5))  # stays armed when the throttle comes up
    assert collective_n(fc, fc.update(0.02, LEVEL, STILL)) == pytest.approx(
        0.5 * fc.platform.max_thrust_n, rel=1e-6)
    # in the air a disarm request must last disarm_debounce_s (one bad frame must not cut
    # the motors); on the floor it is immediate
    debounce = fc.config.disarm_debounce_s
    fc.receive(radio(0.03, thrust=0.0, armed=False))
    assert fc.update(0.03, LEVEL, STILL) != [0.0] * 4 and fc.armed
    fc.receive(radio(0.03 + debounce - 0.005, thrust=0.0, armed=False))
    assert fc.update(0.03 + debounce - 0.005, LEVEL, STILL) != [0.0] * 4 and fc.armed
    fc.receive(radio(0.03 + debounce, thrust=0.0, armed=False))
    assert fc.update(0.03 + debounce, LEVEL, STILL) == [0.0] * 4 and not fc.armed
    fc.receive(radio(0.5, thrust=0.05))
    fc.update(0.5, LEVEL, STILL)
    assert fc.armed and fc.arm_count == 2
    fc.receive(radio(0.51, thrust=0.0, armed=False))
    assert fc.update(0.51, LEVEL, STILL, landed=True) == [0.0] * 4 and not fc.armed


def test_no_arm_check_when_disabled() -> None:
    fc = make_fc(arm_max_thrust=1.0)
    fc.receive(radio(0.0, thrust=0.6))
    fc.update(0.0, LEVEL, STILL)
    assert fc.armed


def armed_fc(**config: object) -> FlightController:
    fc = make_fc(**config)
    fc.receive(radio(0.0, thrust=0.0))
    fc.update(0.0, LEVEL, STILL)
    fc.receive(radio(0.01, thrust=fc.platform.hover_thrust_fraction))
    fc.update(0.01, LEVEL, STILL)
    assert fc.armed
    return fc


def test_failsafe_descends_level_after_the_timeout_then_disarms_on_touchdown() -> None:
    fc = armed_fc()
    timeout = fc.config.failsafe_timeout_s
    fc.update(0.01 + timeout - 0.001, LEVEL, STILL)
    assert not fc.failsafe and fc.state(0.01 + timeout - 0.001).link
    speeds = fc.update(0.01 + timeout + 0.001, LEVEL, STILL)
    assert fc.failsafe and fc.armed and fc.failsafe_count == 1
    assert not fc.state(0.01 + timeout + 0.001).link
    expected = fc.config.failsafe_descent_hover_ratio * fc.platform.weight_n
    assert collective_n(fc, speeds) == pytest.approx(expected, rel=1e-6)
    assert fc.update(0.5, LEVEL, STILL, landed=True) == [0.0] * 4 and not fc.armed


def test_failsafe_descent_gives_up_after_its_time_limit() -> None:
    fc = armed_fc(failsafe_disarm_after_s=1.0)
    fc.update(0.3, LEVEL, STILL)
    assert fc.failsafe and fc.armed
    fc.update(1.2, LEVEL, STILL)
    assert fc.armed
    fc.update(1.31, LEVEL, STILL)
    assert not fc.armed


def test_idle_failsafe_stops_the_motors_at_once() -> None:
    fc = armed_fc(failsafe_action="idle")
    assert fc.update(0.3, LEVEL, STILL) == [0.0] * 4
    assert fc.failsafe and not fc.armed


def test_link_back_ends_the_failsafe_but_rearming_needs_low_throttle() -> None:
    fc = armed_fc(failsafe_action="idle")
    fc.update(0.3, LEVEL, STILL)
    assert not fc.armed
    fc.receive(radio(0.4, thrust=0.5))
    fc.update(0.4, LEVEL, STILL)
    assert not fc.failsafe and not fc.armed
    fc.receive(radio(0.41, thrust=0.0))
    fc.update(0.41, LEVEL, STILL)
    assert fc.armed


@pytest.mark.parametrize("frame", ["quad_plus", "quad_x", "hexa"])
def test_setpoints_produce_moments_of_the_right_sign(frame: str) -> None:
    fc = make_fc(frame)
    hover = fc.platform.hover_thrust_fraction
    fc.receive(radio(0.0))
    fc.update(0.0, LEVEL, STILL)
    for (roll, pitch, yaw_rate), axis in (((0.1, 0, 0), 1), ((0, 0.1, 0), 2), ((0, 0, 0.5), 3)):
        fc.reset()
        fc.receive(radio(0.0))
        fc.update(0.0, LEVEL, STILL)
        fc.receive(radio(0.01, hover, roll=roll, pitch=pitch, yaw_rate=yaw_rate))
        speeds = fc.update(0.01, LEVEL, STILL)
        wrench = fc.mixer.wrench([fc.platform.thrust_coefficient_n_s2 * w * w for w in speeds])
        assert wrench[axis] > 0, (frame, axis, wrench)
        others = [abs(wrench[i]) for i in (1, 2, 3) if i != axis]
        assert max(others) < 1e-3 * abs(wrench[axis])


def test_measured_tilt_is_corrected() -> None:
    fc = armed_fc()
    tilted_right = quat_from_euler_zyx(0.0, 0.0, 0.2)  # rolled right, setpoint level
    speeds = fc.update(0.02, tilted_right, STILL)
    wrench = fc.mixer.wrench([fc.platform.thrust_coefficient_n_s2 * w * w for w in speeds])
    assert wrench[1] < 0  # rolls back left
    spinning_left = fc.update(0.022, LEVEL, (0.0, 0.0, 1.0))
    wrench = fc.mixer.wrench([fc.platform.thrust_coefficient_n_s2 * w * w
                              for w in spinning_left])
    assert wrench[3] < 0  # yaw-rate loop brakes the spin


def test_heading_target_is_held() -> None:
    fc = armed_fc()
    fc.receive(radio(0.02, fc.platform.hover_thrust_fraction, heading=0.3))
    speeds = fc.update(0.02, LEVEL, STILL)
    wrench = fc.mixer.wrench([fc.platform.thrust_coefficient_n_s2 * w * w for w in speeds])
    assert wrench[3] > 0  # turns left towards +0.3 rad


def test_integrators_do_not_wind_up_on_the_ground() -> None:
    fc = make_fc()
    for k in range(500):  # tilted on the ground at zero thrust for a second
        fc.receive(radio(k * DT, thrust=0.0))
        fc.update(k * DT, quat_from_euler_zyx(0.0, 0.0, 0.3), STILL)
    assert fc.armed and fc._integral == [0.0, 0.0, 0.0]
