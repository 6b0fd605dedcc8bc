"""The radio policy: nothing before the first command, failsafe on silence, clamps, slew
limits, DSM frames."""

from __future__ import annotations

import math

import pytest

from uav_corridor.common.command import AttitudeThrustCommand, NonFiniteCommandError
from uav_corridor.control.radio import DsmEncoder, OutputReason, RadioCore, RadioLimits
from uav_corridor.protocols import dsm
from uav_corridor.protocols.rc import StickMapping

STICKS = StickMapping()


def core(**limits) -> RadioCore:
    return RadioCore(STICKS, RadioLimits(**limits), channel_count=7)


def test_nothing_before_the_first_command_then_failsafe_after_silence() -> None:
    c = core(failsafe_descent_ratio=0.8, failsafe_disarm_after_s=5.0, failsafe_hold_s=0.0)
    assert c.output(0.0) is None  # R10: a restarted bridge must not disarm the vehicle
    assert c.output(30.0) is None  # the vehicle's receiver failsafe covers the silence
    c.accept(AttitudeThrustCommand(1.0, 0.1, 0.0, 0.0, 0.5, True), 1.0)
    assert not c.output(1.05).failsafe
    late = c.output(1.2)  # the ground station went silent in flight: level, slow descent
    assert late.failsafe and late.reason is OutputReason.DESCENT
    assert late.silent_s == pytest.approx(0.2) and "for 0.20 s" in late.text
    assert late.command.armed and late.command.roll_rad == pytest.approx(0.0, abs=1e-3)
    assert late.command.thrust == pytest.approx(0.4, abs=1e-3)
    assert late.channels_us[5] == late.channels_us[6] == STICKS.centre_us  # aux channels
    landed = c.output(6.5)  # silent for longer than failsafe_disarm_after_s: disarmed
    assert landed.failsafe and not landed.command.armed and landed.command.thrust == 0.0
    assert landed.reason is OutputReason.DISARMED
    assert landed.channels_us[STICKS.arm_channel] == STICKS.low_us
    c.accept(AttitudeThrustCommand(7.0, 0.0, 0.0, 0.0, 0.0, False), 7.0)
    assert not c.output(7.01).command.armed
    assert not c.output(8.0).command.armed  # silent after a disarmed command: disarmed


def test_the_failsafe_holds_the_mean_throttle_then_descends_from_it() -> None:
    """A controller restart is bridged at height: the level hold at the throttle the
    commands averaged over about a second, then the descent from it."""
    c = core(failsafe_descent_ratio=0.9, failsafe_hold_s=1.0)
    t = 0.0
    while t < 3.0:  # hovering at 0.45, one last 5 ms command at 0.9 (a climb's jolt)
        c.accept(AttitudeThrustCommand(t, 0.0, 0.0, 0.0, 0.45, True), t)
        t = round(t + 0.005, 6)
    c.accept(AttitudeThrustCommand(t, 0.1, 0.0, 0.0, 0.9, True), t)
    held = c.output(t + 0.5)
    assert held.reason is OutputReason.HOLD and held.command.armed
    assert held.command.roll_rad == pytest.approx(0.0, abs=1e-3)
    assert held.command.thrust == pytest.approx(0.45, abs=0.01)  # the mean, not the jolt
    down = c.output(t + 1.2)
    assert down.reason is OutputReason.DESCENT
    assert down.command.thrust == pytest.approx(0.9 * 0.45, abs=0.01)


def test_non_finite_command_keeps_the_previous_one() -> None:
    c = core()
    good = AttitudeThrustCommand(0.0, 0.1, 0.0, 0.0, 0.5, True)
    c.accept(good, 0.0)
    with pytest.raises(NonFiniteCommandError):
        c.accept(AttitudeThrustCommand(0.0, math.nan, 0.0, 0.0, 0.5, True), 0.01)
    assert c.output(0.02).command.roll_rad == pytest.approx(0.1, abs=1e-3)


def test_slew_limit_and_clamp() -> None:
    c = core(stick_slew_us_per_s=1000.0, throttle_slew_us_per_s=2000.0)
    c.accept(AttitudeThrustCommand(0.0, 0.0, 0.0, 0.0, 0.0, True), 0.0)
    first = c.output(0.0)  # the first frame is the command itself (nothing to slew from)
    assert first.channels_us[STICKS.throttle_channel] == STICKS.low_us
    c.accept(AttitudeThrustCommand(0.0, 5.0, 0.0, 0.0, 1.0, True), 0.0)
    out = c.output(0.1)
    assert out.channels_us[STICKS.aileron_channel] == pytest.approx(STICKS.centre_us + 100)
    assert out.channels_us[STICKS.throttle_channel] == pytest.approx(STICKS.low_us + 200)
    assert out.channels_us[STICKS.arm_channel] == STICKS.high_us  # never slewed
    for k in range(2, 30):
        c.accept(AttitudeThrustCommand(0.1 * k, 5.0, 0.0, 0.0, 1.0, True), 0.1 * k)
        out = c.output(0.1 * k)
    assert out.channels_us[STICKS.aileron_channel] == STICKS.high_us  # clamped at endpoint
    assert out.command.roll_rad == pytest.approx(STICKS.max_tilt_rad)


def test_channel_count_must_cover_the_mapping() -> None:
    with pytest.raises(ValueError, match="does not cover"):
        RadioCore(STICKS, RadioLimits(), channel_count=4)


@pytest.mark.parametrize("fmt", [dsm.DsmFormat.DSM2_1024_22MS, dsm.DsmFormat.DSM2_2048_11MS])
def test_dsm_encoder_alternates_frame_pairs(fmt: dsm.DsmFormat) -> None:
    enc = DsmEncoder(fmt, dsm.PX4)
    us = {ch: 1100.0 + 50 * ch for ch in range(10)}
    a, b, c = (enc.next_frame(us) for _ in range(3))
    assert a == c and a != b
    got = {**dsm.decode_frame(a, fmt.bits).channels, **dsm.decode_frame(b, fmt.bits).channels}
    assert got == enc.counts(us)
    for ch, count in got.items():
        assert abs(dsm.PX4.to_us(count, fmt.bits) - us[ch]) <= 1.2
