"""The commanded acceleration: sign conventions, the closed forms against scipy, the inverse,
and the zero-order hold of commands over a prediction interval."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from uav_corridor.common.command import AttitudeThrustCommand
from uav_corridor.estimation.known_input import (
    CommandHistory,
    KnownInputConfig,
    acceleration_from_attitude,
    attitude_thrust_for_acceleration,
    commanded_acceleration,
)
from uav_corridor.estimation.types import InvalidMeasurementError

G = 9.81
A_MAX = 20.0
HOVER = G / A_MAX
angles = st.floats(-1.2, 1.2)


def cmd(roll: float = 0.0, pitch: float = 0.0, thrust: float = HOVER, armed: bool = True,
        stamp: float = 0.0) -> AttitudeThrustCommand:
    return AttitudeThrustCommand(stamp, roll, pitch, 0.0, thrust, armed)


@pytest.mark.parametrize(("roll", "pitch", "yaw", "axis", "sign"), [
    (0.2, 0.0, 0.0, 1, -1.0),          # roll right -> -y
    (0.0, 0.2, 0.0, 0, +1.0),          # nose down -> +x
    (0.0, 0.2, math.pi / 2, 1, +1.0),  # facing +y, nose down -> +y
    (0.2, 0.0, math.pi / 2, 0, +1.0),  # facing +y, roll right -> +x
])
def test_sign_conventions(roll: float, pitch: float, yaw: float, axis: int, sign: float) -> None:
    a = commanded_acceleration(cmd(roll, pitch, 0.6), yaw, A_MAX, G)
    assert sign * a[axis] > 1.0
    assert abs(a[1 - axis]) < 1e-9


def test_hover_thrust_balances_gravity() -> None:
    np.testing.assert_allclose(commanded_acceleration(cmd(), 0.3, A_MAX, G), 0.0, atol=1e-12)


@given(angles, angles, st.floats(-math.pi, math.pi), st.floats(0.0, 1.0))
def test_closed_form_matches_scipy_zyx(roll: float, pitch: float, yaw: float,
                                       thrust: float) -> None:
    r = Rotation.from_euler("ZYX", [yaw, pitch, roll])
    expected = thrust * A_MAX * r.apply([0.0, 0.0, 1.0]) - np.array([0.0, 0.0, G])
    np.testing.assert_allclose(commanded_acceleration(cmd(roll, pitch, thrust), yaw, A_MAX, G),
                               expected, atol=1e-9)
    np.testing.assert_allclose(acceleration_from_attitude(r.as_quat(), thrust, A_MAX, G),
                               expected, atol=1e-9)


@given(st.floats(-6, 6), st.floats(-6, 6), st.floats(-6, 6), st.floats(-math.pi, math.pi))
def test_inverse_reproduces_the_acceleration(ax: float, ay: float, az: float, yaw: float
                                             ) -> None:
    accel = np.array([ax, ay, az])
    roll, pitch, thrust = attitude_thrust_for_acceleration(accel, yaw, A_MAX, G)
    np.testing.assert_allclose(commanded_acceleration(cmd(roll, pitch, thrust), yaw, A_MAX, G),
                               accel, atol=1e-9)


def test_inverse_rejects_free_fall() -> None:
    with pytest.raises(InvalidMeasurementError, match="free fall"):
        attitude_thrust_for_acceleration(np.array([0.0, 0.0, -G]), 0.0, A_MAX, G)


def history(**overrides: float | bool) -> CommandHistory:
    return CommandHistory(KnownInputConfig(max_thrust_accel_m_s2=A_MAX, **overrides))


def test_segments_hold_each_command_until_the_next() -> None:
    h = history()
    first, second = cmd(0.1), cmd(0.2)
    h.add(first, 1.000)
    h.add(second, 1.005)
    segments = h.segments(1.002, 1.010)
    assert [c for _, c in segments] == [first, second]
    np.testing.assert_allclose([d for d, _ in segments], [0.003, 0.005])


def test_segments_without_command_before_it_arrives_and_after_the_timeout() -> None:
    h = history(timeout_s=0.02)
    c = cmd(0.1)
    h.add(c, 1.01)
    segments = h.segments(1.0, 1.05)
    assert [c_ for _, c_ in segments] == [None, c, None]
    np.testing.assert_allclose([d for d, _ in segments], [0.01, 0.02, 0.02])


@pytest.mark.parametrize("command", [cmd(armed=False), cmd(thrust=0.1)])
def test_disarmed_or_idle_commands_are_no_input(command: AttitudeThrustCommand) -> None:
    h = history(min_thrust_accel_m_s2=4.0)
    h.add(command, 0.0)
    assert h.segments(0.0, 0.01) == [(0.01, None)]


def test_delay_shifts_the_effect_and_disabled_means_no_input() -> None:
    h = history(delay_s=0.004)
    c = cmd(0.1)
    h.add(c, 1.0)
    segments = h.segments(1.0, 1.01)
    assert [x for _, x in segments] == [None, c]
    np.testing.assert_allclose(segments[0][0], 0.004)
    off = history(enabled=False)
    off.add(c, 1.0)
    assert off.segments(1.0, 1.01) == [(pytest.approx(0.01), None)]


def test_time_going_backwards_forgets_old_commands_and_nan_is_rejected() -> None:
    h = history()
    h.add(cmd(0.1), 100.0)
    late = cmd(0.2)
    h.add(late, 5.0)
    assert [c for _, c in h.segments(5.0, 5.01)] == [late]
    with pytest.raises(InvalidMeasurementError, match="non-finite"):
        h.add(cmd(float("nan")), 6.0)
