"""Control laws and the acceleration -> attitude/thrust map."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from uav_corridor.control.laws import (
    GRAVITY_M_S2,
    NO_SATURATION,
    CascadedPid,
    Limits,
    PidGains,
    Saturation,
    SlidingMode,
    SlidingModeGains,
    thrust_and_attitude,
    wrap_angle,
    yaw_of_quaternion,
)

LIMITS = Limits()
MAX_ACC = 24.0  # m/s^2 of thrust at full throttle


@pytest.mark.parametrize(("accel", "yaw", "roll_sign", "pitch_sign"), [
    ((1.0, 0.0, 0.0), 0.0, 0, +1),  # forward: nose down (positive pitch)
    ((0.0, -1.0, 0.0), 0.0, +1, 0),  # to -y: bank right (positive roll)
    ((0.0, 1.0, 0.0), math.pi / 2, 0, +1),  # +y while facing +y: nose down
    ((1.0, 0.0, 0.0), math.pi / 2, +1, 0),  # +x while facing +y: that is to the right
])
def test_sign_conventions(accel, yaw, roll_sign, pitch_sign) -> None:
    out = thrust_and_attitude(accel, yaw, MAX_ACC, LIMITS)
    for value, sign in ((out.roll_rad, roll_sign), (out.pitch_rad, pitch_sign)):
        if sign == 0:
            assert abs(value) < 1e-9
        else:
            assert value * sign > 0.03


def test_hover_thrust_is_weight_over_max() -> None:
    out = thrust_and_attitude((0.0, 0.0, 0.0), 0.3, MAX_ACC, LIMITS)
    assert out.thrust == pytest.approx(GRAVITY_M_S2 / MAX_ACC)
    assert out.saturation == NO_SATURATION


@given(st.floats(-50, 50), st.floats(-50, 50), st.floats(-50, 50), st.floats(-4, 4))
def test_limits_always_hold(ax: float, ay: float, az: float, yaw: float) -> None:
    out = thrust_and_attitude((ax, ay, az), yaw, MAX_ACC, LIMITS)
    tilt = math.acos(math.cos(out.roll_rad) * math.cos(out.pitch_rad))
    assert tilt <= LIMITS.max_tilt_rad + 1e-9
    assert LIMITS.min_thrust <= out.thrust <= LIMITS.max_thrust
    if math.hypot(ax, ay) > LIMITS.max_accel_xy_m_s2:
        assert out.saturation.x and out.saturation.y


def test_pid_integrator_anti_windup() -> None:
    pid = CascadedPid(PidGains())
    err, vel = (0.0, 0.0, 1.0), (0.0, 0.0, 0.0)
    for _ in range(1000):
        pid.acceleration(err, vel, (0, 0, 0), (0, 0, 0), 0.005)
        pid.update_integrators(err, pid.last_vel_err, 0.005, Saturation(False, False, True))
    assert pid.integral[2] == 0.0  # saturated in the error's direction: frozen
    for _ in range(5000):
        pid.acceleration(err, vel, (0, 0, 0), (0, 0, 0), 0.005)
        pid.update_integrators(err, pid.last_vel_err, 0.005, NO_SATURATION)
    assert pid.integral[2] == pytest.approx(PidGains().vertical.integral_limit_m_s2)


def test_pid_velocity_setpoint_is_limited() -> None:
    pid = CascadedPid(PidGains())
    a = pid.acceleration((100.0, 0.0, 0.0), (0, 0, 0), (0, 0, 0), (0, 0, 0), 0.005)
    g = PidGains().horizontal
    assert a[0] == pytest.approx(g.vel_p_1_s * g.max_speed_m_s)


def test_sliding_mode_pushes_towards_the_surface() -> None:
    smc = SlidingMode(SlidingModeGains())
    a_low = smc.acceleration((0.0, 0.0, 0.5), (0, 0, 0), (0, 0, 0), (0, 0, 0), 0.005)
    a_rising = smc.acceleration((0.0, 0.0, 0.5), (0, 0, 2.0), (0, 0, 0), (0, 0, 0), 0.005)
    assert a_low[2] > 0 > a_rising[2]
    assert a_low[0] == 0.0
    for _ in range(10000):
        smc.update_integrators((0.0, 0.0, 1.0), (0, 0, 0), 0.005, NO_SATURATION)
    g = SlidingModeGains()
    assert smc.sigma[2] * g.kappa_z_1_s2 == pytest.approx(g.integral_limit_m_s)


def test_angles() -> None:
    assert wrap_angle(3 * math.pi) == pytest.approx(-math.pi)
    q = (0.0, 0.0, math.sin(0.35), math.cos(0.35))
    assert yaw_of_quaternion(q) == pytest.approx(0.7)
