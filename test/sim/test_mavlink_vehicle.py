"""The vehicle's MAVLink side against pymavlink's own encoder and parser, and against real
autopilot link traffic (flight.tlog)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink
from scipy.spatial.transform import Rotation

from uav_corridor.protocols.rc import StickMapping
from uav_corridor.sim.mavlink_vehicle import (
    MavlinkVehicle,
    VehicleStatus,
    enu_flu_from_ned_frd,
    ned_frd_from_enu_flu,
)
from uav_corridor.util.paths import DataNotFoundError, require_shared_data

GCS = ("127.0.0.1", 14550)
STICKS = StickMapping()
IGNORE_RATES = (mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE
                | mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE)


@pytest.fixture
def gcs() -> mavlink.MAVLink:
    return mavlink.MAVLink(None, srcSystem=255, srcComponent=190)


def pack(gcs: mavlink.MAVLink, msg: mavlink.MAVLink_message) -> bytes:
    return bytes(msg.pack(gcs))


def attitude_target(gcs: mavlink.MAVLink, roll: float, pitch: float, yaw: float,
                    thrust: float, yaw_rate: float | None = None, target: int = 1,
                    extra_mask: int = 0) -> bytes:
    """MAVLink convention: FRD body in NED, aerospace roll/pitch/yaw (pitch up +)."""
    x, y, z, w = Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_quat()
    mask = IGNORE_RATES | extra_mask
    if yaw_rate is None:
        mask |= mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE
    return pack(gcs, gcs.set_attitude_target_encode(0, target, 1, mask, [w, x, y, z], 0.0,
                                                    0.0, yaw_rate or 0.0, thrust))


def test_attitude_target_converts_to_flu_enu_conventions(gcs: mavlink.MAVLink) -> None:
    vehicle = MavlinkVehicle(STICKS)
    # right wing down 0.1, nose up 0.05, heading north: project roll +0.1 (banks right),
    # pitch -0.05 (positive is nose down), heading pi/2 in ENU (north = +y)
    (out,) = vehicle.feed(attitude_target(gcs, 0.1, 0.05, 0.0, 0.6), GCS, 3.0)
    cmd = out.command
    assert cmd.roll_rad == pytest.approx(0.1) and cmd.pitch_rad == pytest.approx(-0.05)
    assert out.yaw_rad == pytest.approx(math.pi / 2)
    assert cmd.yaw_rate_rad_s == 0.0 and cmd.thrust == pytest.approx(0.6)
    assert cmd.stamp_s == 3.0 and out.source == "mavlink" and not cmd.armed
    assert vehicle.ground_station == GCS


def test_body_yaw_rate_is_clockwise_positive_in_mavlink(gcs: mavlink.MAVLink) -> None:
    vehicle = MavlinkVehicle(STICKS)
    (out,) = vehicle.feed(attitude_target(gcs, 0.0, 0.0, 0.0, 0.5, yaw_rate=0.4), GCS, 0.0)
    assert out.command.yaw_rate_rad_s == pytest.approx(-0.4) and out.yaw_rad is None


def test_throttle_ignore_keeps_the_last_thrust_and_attitude_ignore_is_unsupported(
        gcs: mavlink.MAVLink) -> None:
    vehicle = MavlinkVehicle(STICKS)
    vehicle.feed(attitude_target(gcs, 0.0, 0.0, 0.0, 0.45), GCS, 0.0)
    (out,) = vehicle.feed(attitude_target(
        gcs, 0.2, 0.0, 0.0, 0.9, extra_mask=mavlink.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE),
        GCS, 0.01)
    assert out.command.thrust == pytest.approx(0.45) and out.command.roll_rad == \
        pytest.approx(0.2)
    assert vehicle.feed(attitude_target(
        gcs, 0.0, 0.0, 0.0, 0.5, extra_mask=mavlink.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE),
        GCS, 0.02) == []
    assert vehicle.counters["unsupported"] == 1


def test_manual_control_axes(gcs: mavlink.MAVLink) -> None:
    vehicle = MavlinkVehicle(STICKS)
    msg = gcs.manual_control_encode(1, 500, -1000, 600, 250, 0)
    (out,) = vehicle.feed(pack(gcs, msg), GCS, 1.0)
    cmd = out.command
    assert cmd.pitch_rad == pytest.approx(0.5 * STICKS.max_tilt_rad)  # forward = nose down
    assert cmd.roll_rad == pytest.approx(-STICKS.max_tilt_rad)  # full left
    assert cmd.thrust == pytest.approx(0.6)
    assert cmd.yaw_rate_rad_s == pytest.approx(-0.25 * STICKS.max_yaw_rate_rad_s)  # right
    (unused,) = vehicle.feed(pack(gcs, gcs.manual_control_encode(1, 0x7FFF, 0, 0x7FFF, 0, 0)),
                             GCS, 1.1)
    assert unused.command.pitch_rad == 0.0 and unused.command.thrust == 0.0


def test_arm_disarm_command_is_acknowledged(gcs: mavlink.MAVLink) -> None:
    vehicle = MavlinkVehicle(STICKS)
    vehicle.feed(attitude_target(gcs, 0.0, 0.0, 0.0, 0.0), GCS, 0.0)
    arm = gcs.command_long_encode(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0,
                                  0, 0)
    (out,) = vehicle.feed(pack(gcs, arm), GCS, 0.1)
    assert out.command.armed and vehicle.counters["arm_requests"] == 1
    (ack,) = gcs.parse_buffer(vehicle.replies.pop())
    assert ack.get_type() == "COMMAND_ACK" and ack.result == mavlink.MAV_RESULT_ACCEPTED
    assert ack.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM and ack.target_system == 255
    (follow,) = vehicle.feed(attitude_target(gcs, 0.0, 0.0, 0.0, 0.3), GCS, 0.2)
    assert follow.command.armed  # the arm state rides on every later setpoint
    disarm = gcs.command_long_encode(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 0, 0, 0,
                                     0, 0, 0)
    (out,) = vehicle.feed(pack(gcs, disarm), GCS, 0.3)
    assert not out.command.armed and out.command.thrust == pytest.approx(0.3)


def test_the_first_arm_requests_can_be_refused(gcs: mavlink.MAVLink) -> None:
    """`fc.refuse_arm_requests` (failing pre-arm checks): a test of the ground station's
    retries (finding R4)."""
    vehicle = MavlinkVehicle(STICKS, refuse_arms=2)
    arm = pack(gcs, gcs.command_long_encode(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1,
                                            0, 0, 0, 0, 0, 0))
    for t in (0.0, 0.2):
        assert vehicle.feed(arm, GCS, t) == []  # not armed
        (ack,) = gcs.parse_buffer(vehicle.replies.pop())
        assert ack.result == mavlink.MAV_RESULT_TEMPORARILY_REJECTED
    (out,) = vehicle.feed(arm, GCS, 0.4)
    assert out.command.armed and vehicle.counters["arm_refused"] == 2
    (ack,) = gcs.parse_buffer(vehicle.replies.pop())
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    assert vehicle.counters["arm_requests"] == 3
    (out,) = vehicle.feed(arm, GCS, 0.5)  # armed already: accepted, nothing refused
    assert out.command.armed and vehicle.counters["arm_refused"] == 2


def test_disarm_in_flight_is_denied_unless_forced(gcs: mavlink.MAVLink) -> None:
    vehicle = MavlinkVehicle(STICKS)

    def arm_disarm(arm: int, force: float = 0.0, landed: bool = False) -> list:
        msg = gcs.command_long_encode(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, arm,
                                      force, 0, 0, 0, 0, 0)
        return vehicle.feed(pack(gcs, msg), GCS, 0.0, landed=landed)

    assert arm_disarm(1, landed=True)[0].command.armed
    assert arm_disarm(0) == []  # flying: refused, still armed
    (ack,) = gcs.parse_buffer(vehicle.replies.pop())
    assert ack.result == mavlink.MAV_RESULT_DENIED and vehicle.counters["disarm_denied"] == 1
    (out,) = vehicle.feed(attitude_target(gcs, 0.0, 0.0, 0.0, 0.5), GCS, 0.1, landed=False)
    assert out.command.armed
    assert not arm_disarm(0, force=21196)[0].command.armed  # forced: accepted in the air
    assert arm_disarm(1, landed=True)[0].command.armed
    assert not arm_disarm(0, landed=True)[0].command.armed  # on the ground: accepted


def test_messages_for_another_vehicle_are_ignored(gcs: mavlink.MAVLink) -> None:
    vehicle = MavlinkVehicle(STICKS, system_id=1)
    assert vehicle.feed(attitude_target(gcs, 0.1, 0.0, 0.0, 0.5, target=7), GCS, 0.0) == []
    assert vehicle.counters["wrong_target"] == 1
    assert len(vehicle.feed(attitude_target(gcs, 0.1, 0.0, 0.0, 0.5, target=0), GCS, 0.0)) == 1


def test_bad_datagrams_are_counted_and_ignored(gcs: mavlink.MAVLink) -> None:
    vehicle = MavlinkVehicle(STICKS, max_datagram_bytes=600)
    good = attitude_target(gcs, 0.1, 0.0, 0.0, 0.5)
    corrupted = bytearray(good)
    corrupted[-1] ^= 0xFF  # CRC no longer matches
    assert vehicle.feed(bytes(corrupted), GCS, 0.0) == []
    assert vehicle.counters["bad_data"] == 1
    assert vehicle.feed(good[:20], GCS, 0.0) == []
    assert vehicle.counters["truncated"] == 1
    assert vehicle.feed(good * 20, GCS, 0.0) == []
    assert vehicle.counters["oversized"] == 1
    assert vehicle.feed(b"not mavlink at all", GCS, 0.0) == []
    assert vehicle.counters["bad_data"] == 2
    assert vehicle.feed(good, ("192.168.1.9", 1), 0.0) == []
    assert vehicle.counters["rejected_sender"] == 1
    # the truncated datagram left nothing behind: the next good one parses at once
    assert len(vehicle.feed(good, GCS, 0.0)) == 1


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=300))
def test_arbitrary_bytes_never_raise(data: bytes) -> None:
    vehicle = MavlinkVehicle(STICKS)
    vehicle.feed(data, GCS, 0.0)
    assert vehicle.counters["datagrams"] == 1


def test_telemetry_decodes_with_pymavlink_in_ned_frd(gcs: mavlink.MAVLink) -> None:
    vehicle = MavlinkVehicle(STICKS, system_id=3, component_id=1,
                             vehicle_type=mavlink.MAV_TYPE_HEXAROTOR)
    # ENU/FLU: heading east, rolled right 0.1, nose down 0.2, turning left at 0.3 rad/s
    q = tuple(Rotation.from_euler("ZYX", [0.0, 0.2, 0.1]).as_quat())
    status = VehicleStatus(12.345, q, (0.05, 0.02, 0.3), armed=True, failsafe=False)
    (hb,) = gcs.parse_buffer(vehicle.heartbeat(status))
    assert hb.get_type() == "HEARTBEAT" and hb.get_srcSystem() == 3
    assert hb.type == mavlink.MAV_TYPE_HEXAROTOR
    assert hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.system_status == mavlink.MAV_STATE_ACTIVE
    (att,) = gcs.parse_buffer(vehicle.attitude(status))
    assert att.time_boot_ms == 12345
    assert att.roll == pytest.approx(0.1, abs=1e-6)  # right wing down stays positive
    assert att.pitch == pytest.approx(-0.2, abs=1e-6)  # nose down is negative in NED
    assert att.yaw == pytest.approx(math.pi / 2, abs=1e-6)  # east
    assert (att.rollspeed, att.pitchspeed, att.yawspeed) == pytest.approx((0.05, -0.02, -0.3))
    disarmed = VehicleStatus(0.0, q, (0, 0, 0), armed=False, failsafe=True)
    (hb,) = gcs.parse_buffer(vehicle.heartbeat(disarmed))
    assert not hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.system_status == mavlink.MAV_STATE_CRITICAL


@settings(max_examples=60, deadline=None)
@given(st.floats(-3.1, 3.1), st.floats(-1.4, 1.4), st.floats(-3.1, 3.1))
def test_frame_conversions_are_inverse(yaw: float, pitch: float, roll: float) -> None:
    q_enu = Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_quat()
    x, y, z, w = ned_frd_from_enu_flu(q_enu).as_quat()
    back = enu_flu_from_ned_frd([w, x, y, z]).as_quat()
    assert np.isclose(abs(np.dot(back, q_enu)), 1.0, atol=1e-9)


@pytest.mark.realdata
def test_real_autopilot_link_traffic_is_survived() -> None:
    """A stretch of a real ArduCopter radio link (MAVLink 1 with corrupted chunks and the
    tlog's timestamps between packets) fed as 1 KiB datagrams: every datagram is handled,
    the ground station's real ARM_DISARM command is recognised."""
    try:
        data = require_shared_data("mavlink", "flight.tlog").read_bytes()
    except DataNotFoundError as exc:
        pytest.skip(str(exc))
    vehicle = MavlinkVehicle(STICKS)
    chunk = data[600_000:900_000]
    for offset in range(0, len(chunk), 1024):
        vehicle.feed(chunk[offset:offset + 1024], GCS, 0.0)
    c = vehicle.counters
    assert c["datagrams"] == math.ceil(len(chunk) / 1024)
    assert c["messages"] > 5000 and c["bad_data"] > 0
    assert c["unsupported"] > 0.9 * c["messages"]  # telemetry the vehicle does not act on
    assert c["arm_requests"] >= 1
