"""The MAVLink arming handshake (finding R4): when ARM_DISARM goes out, what is reported."""

from __future__ import annotations

import pytest

from uav_corridor.control.arming import ArmingConfig, ArmingHandshake, VehicleArming

ACCEPTED, REJECTED, DENIED = 0, 1, 2  # MAV_RESULT
CONFIG = ArmingConfig(retry_s=0.25, confirm_s=1.5, timeout_s=5.0)


def sends(hs: ArmingHandshake, want: bool, armed: bool | None, t0: float, t1: float,
          acks: dict[float, int] | None = None, dt: float = 0.01) -> list[float]:
    out, t = [], t0
    while t < t1:
        for when, result in (acks or {}).items():
            if abs(t - when) < dt / 2:
                hs.on_ack(result, t)
        if hs.due(want, armed, t):
            out.append(round(t, 3))
        t = round(t + dt, 6)
    return out


def test_one_send_on_a_change_then_retries_while_nothing_accepts_it() -> None:
    hs = ArmingHandshake(CONFIG)
    assert sends(hs, True, False, 0.0, 1.0) == [0.0, 0.25, 0.5, 0.75]
    assert hs.retries == 3 and hs.state(False) is VehicleArming.ARMING


def test_rejections_are_retried_and_an_accepted_ack_waits_for_the_heartbeat() -> None:
    hs = ArmingHandshake(CONFIG)
    got = sends(hs, True, False, 0.0, 3.0, {0.05: REJECTED, 0.3: REJECTED, 0.55: ACCEPTED})
    # 0.0 refused, 0.25 refused, 0.5 accepted: then quiet for confirm_s, then once more
    assert got == pytest.approx([0.0, 0.25, 0.5, 2.05, 2.3, 2.55, 2.8], abs=0.011)
    assert (hs.acks_rejected, hs.acks_accepted) == (2, 1)
    assert not hs.due(True, True, 3.0) and hs.state(True) is VehicleArming.ARMED


def test_it_gives_up_after_the_timeout_and_says_refused() -> None:
    hs = ArmingHandshake(CONFIG)
    got = sends(hs, True, False, 0.0, 8.0, {t / 4 + 0.05: DENIED for t in range(32)})
    assert got[-1] <= 5.0 and len(got) == 21 and hs.gave_up == 1
    assert hs.state(False) is VehicleArming.REFUSED
    assert sends(hs, False, False, 8.0, 9.0) == []  # the vehicle is disarmed already
    assert hs.state(False) is VehicleArming.DISARMED


@pytest.mark.parametrize("armed, expected", [
    (None, VehicleArming.UNKNOWN), (True, VehicleArming.DISARMING),
    (False, VehicleArming.DISARMED)])
def test_what_is_reported(armed: bool | None, expected: VehicleArming) -> None:
    hs = ArmingHandshake(CONFIG)
    hs.due(False, armed, 0.0)
    assert hs.state(armed) is expected


def test_without_a_heartbeat_it_sends_once_per_change() -> None:
    hs = ArmingHandshake(CONFIG)
    assert sends(hs, True, None, 0.0, 2.0) == [0.0]
    assert sends(hs, False, None, 2.0, 3.0) == [2.0]


def test_the_report_text_round_trips() -> None:
    for state in VehicleArming:
        assert VehicleArming.parse(state.value) is state
    with pytest.raises(ValueError):
        VehicleArming.parse("armed-ish")
