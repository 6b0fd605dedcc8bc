"""Radio frames with flipped bytes, as the UDP fault proxy makes them.

MAVLink 2 carries a CRC-16 (with CRC_EXTRA): the sim's receiver rejects and counts every
packet with a flipped byte. A DSM2 frame carries no checksum (finding R3 of
docs/reliability.md): a flipped byte is caught by the frame's structure (system byte,
channel ids: counted by the sim's receiver) or decodes to other stick values, some with the
arm switch low; the flight controller's disarm debounce keeps one such frame from cutting the
motors in the air, while a switch held low still disarms."""

from __future__ import annotations

import collections
import random

from uav_corridor.common.command import AttitudeThrustCommand
from uav_corridor.common.platform import load_platform
from uav_corridor.control.radio import DsmEncoder, RadioCore, RadioLimits
from uav_corridor.faults.udp_proxy import flip_bytes
from uav_corridor.protocols.dsm import FIRMWARE_MAPPINGS, DsmFormat
from uav_corridor.protocols.rc import StickMapping
from uav_corridor.sim.flight_controller import FlightController, FlightControllerConfig
from uav_corridor.sim.mavlink_vehicle import MavlinkVehicle
from uav_corridor.sim.mixer import Mixer, rotor_layout
from uav_corridor.sim.radio import DsmReceiver

HOVER = AttitudeThrustCommand(0.0, 0.0, 0.0, 0.0, 0.49, True)
STICKS = StickMapping()
REJECTED = ("truncated", "oversized", "unknown_system", "malformed")


def hover_frame() -> bytes:
    """The frame radio_bridge sends for a level hover command (2048/11 ms, PX4 counts)."""
    core = RadioCore(STICKS, RadioLimits(), 7)
    for i in range(50):  # past the slew limits
        core.accept(HOVER, 0.011 * i)
        out = core.output(0.011 * i)
    encoder = DsmEncoder(DsmFormat.from_name("dsm2_2048_11ms"), FIRMWARE_MAPPINGS["px4"])
    return encoder.next_frame(out.channels_us)


def decode_corrupted(frames: int, seed: int = 0) -> collections.Counter:
    """Feed a receiver one good frame, then one with a flipped byte; classify the result."""
    good, rng, out = hover_frame(), random.Random(seed), collections.Counter()
    for _ in range(frames):
        receiver = DsmReceiver(STICKS)
        receiver.feed(good, "127.0.0.1", 0.0)
        radio = receiver.feed(flip_bytes(good, 1, rng), "127.0.0.1", 0.011)
        if radio is None:
            assert sum(receiver.counters[k] for k in REJECTED) == 1  # every rejection counted
            out["counted"] += 1
            continue
        cmd = radio.command
        error = max(abs(cmd.thrust - HOVER.thrust), abs(cmd.roll_rad), abs(cmd.pitch_rad),
                    abs(cmd.yaw_rate_rad_s) / 2.5)  # full rudder is 3 rad/s, full tilt 0.5
        out["disarm" if not cmd.armed else "harmless" if error < 0.02 else
            "wrong sticks"] += 1
    return out


def test_mavlink_rejects_and_counts_every_packet_with_flipped_bytes() -> None:
    from pymavlink.dialects.v20 import common as mavlink

    gcs = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    mask = (mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE
            | mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE)
    packet = bytes(gcs.set_attitude_target_encode(0, 1, 1, mask, [1.0, 0.0, 0.0, 0.0], 0.0,
                                                  0.0, 0.0, 0.49).pack(gcs))
    vehicle, rng = MavlinkVehicle(STICKS), random.Random(0)
    assert len(vehicle.feed(packet, ("127.0.0.1", 14550), 0.0)) == 1  # the good one passes
    for flips in (1, 2, 4) * 500:
        assert vehicle.feed(flip_bytes(packet, flips, rng), ("127.0.0.1", 14550), 0.0) == []
    counted = sum(vehicle.counters[k] for k in ("bad_data", "truncated", "unsupported"))
    assert counted >= 1500  # a flipped length byte can leave two bad pieces in one datagram
    assert vehicle.counters["commands"] == 1  # (a flipped message id is 'unsupported')


def test_one_flipped_byte_per_frame_is_counted_or_decodes_to_other_sticks() -> None:
    n = 4000
    result = decode_corrupted(n)
    assert sum(result.values()) == n
    # measured (seed 0): counted ~23 %, harmless ~54 %, wrong sticks ~23 %, disarm ~0.3 %
    assert 0.15 < result["counted"] / n < 0.35
    assert 0.4 < result["harmless"] / n < 0.7
    assert 0.1 < result["wrong sticks"] / n < 0.35
    assert result["disarm"] > 0  # the hazard exists


def disarming_corruption() -> bytes:
    good, rng = hover_frame(), random.Random(1)
    for _ in range(100000):
        bad = flip_bytes(good, 1, rng)
        receiver = DsmReceiver(STICKS)
        receiver.feed(good, "127.0.0.1", 0.0)
        radio = receiver.feed(bad, "127.0.0.1", 0.0)
        if radio is not None and not radio.command.armed:
            return bad
    raise AssertionError("no disarming corruption found")


def test_one_corrupted_frame_does_not_disarm_an_airborne_vehicle() -> None:
    platform = load_platform("micro_quad")
    fc = FlightController(platform, Mixer(rotor_layout(platform.frame, platform.arm_length_m),
                                          platform.torque_coefficient_n_m_s2
                                          / platform.thrust_coefficient_n_s2),
                          FlightControllerConfig(), 0.002)
    level, still = (0.0, 0.0, 0.0, 1.0), (0.0, 0.0, 0.0)
    receiver = DsmReceiver(STICKS)
    good = hover_frame()
    low = RadioCore(STICKS, RadioLimits(), 7)
    low.accept(AttitudeThrustCommand(0.0, 0.0, 0.0, 0.0, 0.0, True), 0.0)
    arm_frame = DsmEncoder(DsmFormat.from_name("dsm2_2048_11ms"),
                           FIRMWARE_MAPPINGS["px4"]).next_frame(low.output(0.0).channels_us)
    t = 0.0
    for frame in [arm_frame] * 3 + [good] * 20:  # arm at low throttle, then hover
        t += 0.011
        fc.receive(receiver.feed(frame, "127.0.0.1", t))
        fc.update(t, level, still)
    assert fc.armed
    t += 0.011
    bad = disarming_corruption()
    corrupted = receiver.feed(bad, "127.0.0.1", t)
    fc.receive(corrupted)
    fc.update(t, level, still)
    for _ in range(5):  # good frames again
        t += 0.011
        fc.receive(receiver.feed(good, "127.0.0.1", t))
        fc.update(t, level, still)
    assert fc.armed
    # the switch held low (the ground station's disarm): disarmed after the debounce
    debounce = FlightControllerConfig().disarm_debounce_s
    t0 = t + 0.011
    while fc.armed and t < t0 + 2 * debounce:
        t += 0.011
        fc.receive(receiver.feed(bad, "127.0.0.1", t))
        fc.update(t, level, still)
    assert not fc.armed and debounce <= t - t0 + 1e-9 < debounce + 0.012
