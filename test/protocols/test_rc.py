"""The transmitter's stick model: command <-> pulse widths, with the sign conventions."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from uav_corridor.common.command import AttitudeThrustCommand, NonFiniteCommandError
from uav_corridor.protocols.rc import StickMapping

STICKS = StickMapping()


@pytest.mark.parametrize(("cmd", "channel", "side"), [
    (AttitudeThrustCommand(0, 0.2, 0, 0, 0.5, True), "aileron_channel", +1),  # roll right
    (AttitudeThrustCommand(0, 0, 0.2, 0, 0.5, True), "elevator_channel", +1),  # nose down
    (AttitudeThrustCommand(0, 0, 0, 1.0, 0.5, True), "rudder_channel", -1),  # yaw left
    (AttitudeThrustCommand(0, 0, 0, 0, 0.9, True), "throttle_channel", +1),
])
def test_sign_conventions(cmd: AttitudeThrustCommand, channel: str, side: int) -> None:
    us = STICKS.command_to_us(cmd)[getattr(STICKS, channel)]
    assert (us - STICKS.centre_us) * side > 0


def test_arm_channel_and_endpoints() -> None:
    armed = STICKS.command_to_us(AttitudeThrustCommand(0, 0, 0, 0, 0, True))
    disarmed = STICKS.command_to_us(AttitudeThrustCommand(0, 9, -9, 99, 2.0, False))
    assert armed[STICKS.arm_channel] == STICKS.high_us
    assert disarmed[STICKS.arm_channel] == STICKS.low_us
    assert disarmed[STICKS.aileron_channel] == STICKS.high_us  # clamped at full deflection
    assert disarmed[STICKS.elevator_channel] == STICKS.low_us
    assert disarmed[STICKS.throttle_channel] == STICKS.high_us
    assert armed[STICKS.throttle_channel] == STICKS.low_us


@given(st.floats(-0.5, 0.5), st.floats(-0.5, 0.5), st.floats(-3, 3), st.floats(0, 1),
       st.booleans())
def test_round_trip(roll: float, pitch: float, yaw_rate: float, thrust: float,
                    armed: bool) -> None:
    cmd = AttitudeThrustCommand(1.0, roll, pitch, yaw_rate, thrust, armed)
    back = STICKS.us_to_command(STICKS.command_to_us(cmd), 1.0)
    for a, b in ((back.roll_rad, roll), (back.pitch_rad, pitch),
                 (back.yaw_rate_rad_s, yaw_rate), (back.thrust, thrust)):
        assert math.isclose(a, b, abs_tol=1e-9)
    assert back.armed is armed


def test_non_finite_never_becomes_pulses() -> None:
    with pytest.raises(NonFiniteCommandError, match="non-finite"):
        STICKS.command_to_us(AttitudeThrustCommand(0, float("nan"), 0, 0, 0.5, True))
    with pytest.raises(ValueError, match="non-finite channel"):
        STICKS.us_to_command({0: 1500.0, 1: float("inf"), 2: 1500.0, 3: 1500.0, 4: 1100.0},
                             0.0)
    with pytest.raises(KeyError):
        STICKS.us_to_command({0: 1500.0}, 0.0)


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"low_us": 1600.0}, "low_us < centre_us < high_us"),
    ({"arm_channel": 0}, "duplicates"),
    ({"max_tilt_rad": 0.0}, "must be positive"),
    ({"arm_threshold_us": 1400.0}, "arm_threshold_us"),
])
def test_invalid_mappings(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        StickMapping(**kwargs)
