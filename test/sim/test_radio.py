"""The vehicle's DSM2 receiver and UDP endpoints, with frames built in the test from the
Spektrum layout (independent of protocols.dsm's encoder)."""

from __future__ import annotations

import socket
import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uav_corridor.protocols.rc import StickMapping
from uav_corridor.sim.radio import DsmReceiver, RadioError, UdpEndpoint

STICKS = StickMapping()


def frame(system: int, words: list[int], fades: int = 0) -> bytes:
    """16 bytes: fades, system, seven big-endian words padded with 0xFFFF."""
    words = words + [0xFFFF] * (7 - len(words))
    return bytes([fades, system]) + struct.pack(">7H", *words)


def word11(channel: int, value: int, phase: int = 0) -> int:
    return (phase << 15) | (channel << 11) | value


def word10(channel: int, value: int) -> int:
    return (channel << 10) | value


def px4_us(count11: int) -> float:
    return round(count11 * 0.583) + 903


def count11(us: float) -> int:
    return round((us - 903) / 0.583)


def test_11bit_frame_becomes_the_stick_command() -> None:
    rx = DsmReceiver(STICKS)
    counts = {0: count11(1500), 1: count11(1700), 2: count11(1300), 3: count11(1600),
              4: count11(1900)}
    cmd = rx.feed(frame(0x12, [word11(c, v) for c, v in counts.items()]), "127.0.0.1", 2.5)
    assert cmd is not None and cmd.source == "dsm2"
    expected = STICKS.us_to_command({c: px4_us(v) for c, v in counts.items()}, 2.5)
    assert cmd.command == expected
    assert cmd.command.roll_rad > 0 and cmd.command.pitch_rad < 0  # aileron up, elevator down
    assert cmd.command.yaw_rate_rad_s < 0 and cmd.command.armed  # rudder up = yaw right
    assert rx.counters["frames"] == rx.counters["commands"] == 1


def test_10bit_frame_counts_are_doubled_by_px4() -> None:
    rx = DsmReceiver(STICKS)
    values = {0: 300, 1: 512, 2: 512, 3: 512, 4: 900}
    cmd = rx.feed(frame(0x01, [word10(c, v) for c, v in values.items()]), "127.0.0.1", 0.0)
    assert cmd is not None
    us = {c: round(2 * v * 0.583) + 903 for c, v in values.items()}
    assert cmd.command == STICKS.us_to_command(us, 0.0)


@pytest.mark.parametrize("system", [0x12, 0xA2, 0xB2])
def test_every_11bit_system_byte_is_accepted(system: int) -> None:
    rx = DsmReceiver(STICKS)
    words = [word11(c, 1024) for c in range(5)]
    assert rx.feed(frame(system, words), "127.0.0.1", 0.0) is not None
    assert rx.last_format is not None and rx.last_format.bits == 11


def test_more_than_seven_channels_come_in_pairs() -> None:
    sticks = StickMapping(arm_channel=8)  # the arm switch lives in the second frame
    rx = DsmReceiver(sticks)
    first = frame(0x12, [word11(c, 1024) for c in range(7)])
    second = frame(0x12, [word11(7, 1024, 1), word11(8, count11(1900), 1),
                          word11(9, 1024, 1)])
    assert rx.feed(first, "127.0.0.1", 0.0) is None
    assert rx.counters["incomplete"] == 1
    cmd = rx.feed(second, "127.0.0.1", 0.011)
    assert cmd is not None and cmd.command.armed
    assert rx.feed(first, "127.0.0.1", 0.022) is not None  # from now on every frame counts


def test_firmware_mapping_is_configurable() -> None:
    words = [word11(c, 1024) for c in range(5)]
    px4 = DsmReceiver(STICKS, "px4").feed(frame(0x12, words), "127.0.0.1", 0.0)
    betaflight = DsmReceiver(STICKS, "betaflight").feed(frame(0x12, words), "127.0.0.1", 0.0)
    # count 1024: PX4 round(597.0) + 903 = 1500 us, Betaflight 988 + 512 = 1500 us
    assert px4.command.thrust == pytest.approx(0.5)
    assert betaflight.command.thrust == pytest.approx(0.5)
    low = [word11(0, 600), *words[1:]]  # PX4 1253 us, Betaflight 1288 us
    px4 = DsmReceiver(STICKS, "px4").feed(frame(0x12, low), "127.0.0.1", 0.0)
    betaflight = DsmReceiver(STICKS, "betaflight").feed(frame(0x12, low), "127.0.0.1", 0.0)
    assert px4.command.thrust != betaflight.command.thrust
    with pytest.raises(ValueError, match="unknown DSM firmware mapping 'spektrum'"):
        DsmReceiver(STICKS, "spektrum")


@pytest.mark.parametrize(("data", "counter"), [
    (frame(0x12, [word11(0, 1)])[:15], "truncated"),
    (b"", "truncated"),
    (frame(0x12, [word11(0, 1)]) + b"\0", "oversized"),
    (bytes(1024), "oversized"),
    (frame(0x7F, [word11(0, 1)]), "unknown_system"),
    (frame(0x12, [word11(1, 5), word11(1, 6)]), "malformed"),  # a channel twice
    (frame(0x12, []), "malformed"),  # no channel at all
])
def test_bad_datagrams_are_counted_and_ignored(data: bytes, counter: str) -> None:
    rx = DsmReceiver(STICKS)
    assert rx.feed(data, "127.0.0.1", 0.0) is None
    assert rx.counters[counter] == 1
    assert rx.counters["frames"] == 0


def test_only_allowed_senders_are_heard() -> None:
    words = [word11(c, 1024) for c in range(5)]
    rx = DsmReceiver(STICKS, allowed_senders=("127.0.0.1",))
    assert rx.feed(frame(0x12, words), "10.0.0.5", 0.0) is None
    assert rx.counters["rejected_sender"] == 1
    anyone = DsmReceiver(STICKS, allowed_senders=())
    assert anyone.feed(frame(0x12, words), "10.0.0.5", 0.0) is not None


ERRORS = ("truncated", "oversized", "unknown_system", "malformed", "rejected_sender")


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=40))
def test_arbitrary_bytes_never_raise_and_are_counted_once(data: bytes) -> None:
    rx = DsmReceiver(STICKS)
    rx.feed(data, "127.0.0.1", 0.0)
    assert rx.counters["frames"] + sum(rx.counters[k] for k in ERRORS) == 1


@settings(max_examples=200, deadline=None)
@given(st.lists(st.integers(0, 2047), min_size=5, max_size=7, unique=False),
       st.sampled_from([0x12, 0xA2, 0xB2]))
def test_any_valid_11bit_frame_decodes_to_a_bounded_command(values: list[int],
                                                            system: int) -> None:
    rx = DsmReceiver(STICKS)
    out = rx.feed(frame(system, [word11(c, v) for c, v in enumerate(values)]), "127.0.0.1", 0.0)
    assert out is not None
    cmd = out.command
    assert 0.0 <= cmd.thrust <= 1.0
    assert abs(cmd.roll_rad) <= STICKS.max_tilt_rad and abs(cmd.pitch_rad) <= STICKS.max_tilt_rad
    assert abs(cmd.yaw_rate_rad_s) <= STICKS.max_yaw_rate_rad_s


def test_udp_endpoint_drains_every_datagram_with_its_sender() -> None:
    endpoint = UdpEndpoint("127.0.0.1", 0)
    try:
        assert endpoint.drain() == []
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sender:
            for k in range(5):
                sender.sendto(bytes([k]) * (k + 1), ("127.0.0.1", endpoint.port))
            got = endpoint.drain()
            assert [d for d, _ in got] == [bytes([k]) * (k + 1) for k in range(5)]
            assert all(addr == ("127.0.0.1", sender.getsockname()[1]) for _, addr in got)
            big = bytes(60000)
            sender.sendto(big, ("127.0.0.1", endpoint.port))
            assert endpoint.drain()[0][0] == big  # oversized datagrams arrive whole
        with pytest.raises(RadioError, match=r"cannot bind UDP 127\.0\.0\.1"):
            UdpEndpoint("127.0.0.1", endpoint.port)
    finally:
        endpoint.close()
