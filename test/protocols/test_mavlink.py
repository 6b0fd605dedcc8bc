"""MAVLink: our messages decode with pymavlink's own parser, valid CRCs, sign conventions;
the input path reads real ArduCopter telemetry with corrupted chunks."""

from __future__ import annotations

import math
import socket
import threading

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from scipy.spatial.transform import Rotation

from uav_corridor.common.command import AttitudeThrustCommand, NonFiniteCommandError
from uav_corridor.control.link import UdpLink, open_link
from uav_corridor.protocols import mavlink as ml
from uav_corridor.util.paths import DataNotFoundError, require_shared_data


class Buffer:
    def __init__(self) -> None:
        self.data = bytearray()

    def write(self, data: bytes) -> int:
        self.data += data
        return len(data)


def parse_all(data: bytes) -> list:
    parser = mavlink.MAVLink(None, 1, 1)  # an independent pymavlink parser (CRC checked)
    parser.robust_parsing = True
    return parser.parse_buffer(bytes(data)) or []


@pytest.fixture
def station() -> tuple[ml.GroundStation, Buffer]:
    buf = Buffer()
    return ml.GroundStation(buf, target_system=1, target_component=1), buf


def test_attitude_target_decodes_to_the_command(station) -> None:
    gs, buf = station
    cmd = AttitudeThrustCommand(3.0, 0.12, -0.2, 0.4, 0.55, True)
    gs.send_attitude_target(cmd, time_boot_ms=1234)
    (msg,) = parse_all(buf.data)
    assert msg.get_type() == "SET_ATTITUDE_TARGET"  # not BAD_DATA: the CRC is valid
    assert buf.data[0] == 0xFD  # MAVLink 2
    assert (msg.target_system, msg.target_component, msg.time_boot_ms) == (1, 1, 1234)
    assert msg.get_srcSystem() == ml.GCS_SYSTEM_ID
    assert msg.thrust == pytest.approx(0.55)
    assert msg.body_yaw_rate == pytest.approx(-0.4)  # FRD: positive is clockwise
    assert not msg.type_mask & mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE
    # independent check of the quaternion: FRD body in NED; roll same sign, pitch flips
    w, x, y, z = msg.q
    _yaw_ned, pitch_ned, roll_ned = Rotation.from_quat([x, y, z, w]).as_euler("ZYX")
    assert roll_ned == pytest.approx(0.12, abs=1e-6)
    assert pitch_ned == pytest.approx(0.2, abs=1e-6)  # nose down (ours +) = nose up (-)
    back = ml.attitude_target_to_command(msg, 3.0, armed=True)
    assert (back.roll_rad, back.pitch_rad, back.yaw_rate_rad_s) == pytest.approx(
        (0.12, -0.2, 0.4), abs=1e-6)


def test_corrupted_byte_fails_the_crc(station) -> None:
    gs, buf = station
    gs.send_attitude_target(AttitudeThrustCommand(0, 0.1, 0.1, 0, 0.5, True), 1)
    corrupted = bytearray(buf.data)
    corrupted[15] ^= 0x01
    assert [m.get_type() for m in parse_all(corrupted)] == ["BAD_DATA"]


def test_manual_control_heartbeat_and_arm(station) -> None:
    gs, buf = station
    gs.send_heartbeat()
    gs.send_manual_control(AttitudeThrustCommand(0, 0.25, -0.5, 1.5, 0.3, True), 0.5, 3.0)
    gs.send_arm(True)
    gs.send_arm(False)
    hb, manual, arm, disarm = parse_all(buf.data)
    assert (hb.type, hb.autopilot) == (mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID)
    assert (manual.x, manual.y, manual.z, manual.r) == (-1000, 500, 300, -500)
    assert ml.is_arm_command(arm) is True and ml.is_arm_command(disarm) is False
    assert ml.is_arm_command(hb) is None
    assert [m.get_seq() for m in (hb, manual, arm, disarm)] == [0, 1, 2, 3]
    back = ml.manual_control_to_command(manual, 0.0, True, 0.5, 3.0)
    assert (back.roll_rad, back.pitch_rad, back.yaw_rate_rad_s, back.thrust) == \
        pytest.approx((0.25, -0.5, 1.5, 0.3))


def test_non_finite_command_is_never_encoded(station) -> None:
    gs, buf = station
    with pytest.raises(NonFiniteCommandError):
        gs.send_attitude_target(AttitudeThrustCommand(0, math.nan, 0, 0, 0.5, True), 0)
    with pytest.raises(NonFiniteCommandError):
        gs.send_manual_control(AttitudeThrustCommand(0, 0, 0, 0, math.inf, True), 0.5, 3.0)
    assert not buf.data
    with pytest.raises(ml.MavlinkError, match="not finite"):
        ml.quaternion_to_roll_pitch([math.nan, 0, 0, 1])


def _vehicle_bytes(armed: bool, seq_start: int = 0) -> bytes:
    tx = mavlink.MAVLink(None, 7, 1)
    tx.seq = seq_start
    mode = mavlink.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0
    out = tx.heartbeat_encode(mavlink.MAV_TYPE_HEXAROTOR, mavlink.MAV_AUTOPILOT_PX4, mode, 0,
                              mavlink.MAV_STATE_ACTIVE).pack(tx)
    tx.seq += 3  # two packets lost on the way
    out += tx.attitude_encode(100, 0.1, -0.2, 1.0, 0, 0, 0).pack(tx)
    return out


def test_vehicle_state_and_link_state() -> None:
    gs = ml.GroundStation(None, target_system=0)
    assert gs.link_state(0.0) == "waiting"
    gcs = mavlink.MAVLink(None, 200, 190)
    gs.receive(gcs.heartbeat_encode(mavlink.MAV_TYPE_GCS, 8, 0, 0, 0).pack(gcs), 0.5)
    assert gs.vehicle is None  # another ground station is not the vehicle
    gs.receive(_vehicle_bytes(armed=True), 1.0)
    v = gs.vehicle
    assert (v.system_id, v.armed, v.heartbeats, v.type_name) == (7, True, 1,
                                                                 "MAV_TYPE_HEXAROTOR")
    assert (v.roll_rad, v.pitch_rad, v.yaw_rad) == pytest.approx((0.1, -0.2, 1.0))
    assert gs.target_system == 7  # learnt from the first vehicle
    assert gs.stats.lost_packets == 2
    assert gs.link_state(2.0) == "connected" and gs.link_state(10.0) == "lost"
    corrupted = bytearray(_vehicle_bytes(armed=False, seq_start=10))
    corrupted[12] ^= 0xFF
    gs.receive(bytes(corrupted), 3.0)
    assert gs.stats.bad_data_chunks >= 1
    assert gs.vehicle.armed  # the corrupted heartbeat saying "disarmed" was not believed
    assert ml.summarise(gs, 3.0)["type"] == "MAV_TYPE_HEXAROTOR"


def _tlog() -> str:
    try:
        return str(require_shared_data("mavlink", "flight.tlog"))
    except DataNotFoundError as exc:
        pytest.skip(str(exc))


@pytest.mark.realdata
def test_tlog_records_split_the_real_log() -> None:
    records = list(ml.tlog_records(_tlog()))
    assert len(records) == 76792
    assert records[0][0] == pytest.approx(1436056003.484195, abs=1e-3)
    assert records[-1][0] - records[0][0] == pytest.approx(1377.0, abs=2.0)  # 23 minutes
    assert all(r[1][0] in (0xFE, 0xFD) for r in records[:1000])


def test_tlog_resyncs_after_garbage(tmp_path) -> None:
    tx = mavlink.MAVLink(None, 1, 1, use_native=False)
    packet = bytes(tx.heartbeat_encode(2, 3, 0, 0, 4).pack(tx, force_mavlink1=True))
    stamp = (1_000_000).to_bytes(8, "big")
    path = tmp_path / "x.tlog"
    path.write_bytes(stamp + packet + b"\x00\x01junk" + stamp + packet)
    records = list(ml.tlog_records(path))
    assert [r[1] for r in records] == [packet, b"\x00\x01junk", packet]


@pytest.mark.realdata
def test_real_tlog_over_udp_reports_vehicle_and_corruption() -> None:
    """flight.tlog's link bytes as a UDP stream into a udpin link: the vehicle (ArduCopter
    quad, sysid 1) is found, the 1314 corrupted chunks pymavlink flags are counted."""
    path = _tlog()
    link = open_link("udpin:127.0.0.1:0")
    assert isinstance(link, UdpLink)
    gs = ml.GroundStation(link, target_system=0)
    received = [0]
    done = threading.Event()

    def reader() -> None:
        while not done.is_set():
            data = link.read(0.05)
            if data:
                gs.receive(data, 0.0)
                received[0] += 1

    thread = threading.Thread(target=reader, daemon=True)
    thread.start()
    chunks = list(ml.replay_bytes(path, chunk_bytes=1024))
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
        for i, chunk in enumerate(chunks):
            tx.sendto(chunk, ("127.0.0.1", link.local_port))
            if i % 64 == 63:  # flow control: never more than 64 datagrams in flight
                while received[0] < i - 32:
                    done.wait(0.001)
        while received[0] < len(chunks):
            done.wait(0.01)
    done.set()
    thread.join(2.0)
    link.close()
    v = gs.vehicle
    assert v is not None
    assert (v.system_id, v.component_id) == (1, 1)
    assert v.type_name == "MAV_TYPE_QUADROTOR"
    assert v.autopilot_name == "MAV_AUTOPILOT_ARDUPILOTMEGA"
    assert v.heartbeats == 1047
    assert v.arm_transitions >= 2  # several arm/disarm cycles
    assert math.isfinite(v.roll_rad) and abs(v.roll_rad) < math.pi
    assert gs.stats.bad_data_chunks == 1314
    assert gs.stats.messages == 76791 - 1314


def test_each_datagram_is_parsed_on_its_own() -> None:
    """A datagram carries whole packets: a truncated one must not eat the next ones."""
    tx = mavlink.MAVLink(None, 1, 1)
    gs = ml.GroundStation(None, target_system=0)
    heartbeat = bytes(tx.heartbeat_encode(2, 3, 0, 0, 4).pack(tx))
    gs.receive(heartbeat, 0.0)
    gs.receive(b"\xfd", 0.1)  # stray byte
    gs.receive(heartbeat[:10], 0.2)  # truncated packet
    got = [m.get_type() for i in range(5)
           for m in gs.receive(bytes(tx.attitude_encode(i, 0, 0, 0, 0, 0, 0).pack(tx)), 0.3)]
    assert got == ["ATTITUDE"] * 5
    assert gs.stats.truncated == 2


def test_serial_stream_packets_may_span_reads() -> None:
    tx = mavlink.MAVLink(None, 1, 1)
    gs = ml.GroundStation(None, target_system=0)
    data = bytes(tx.heartbeat_encode(2, 3, 0, 0, 4).pack(tx)) * 3
    got = []
    for i in range(0, len(data), 7):
        got += [m.get_type() for m in gs.receive(data[i:i + 7], 0.0, datagram=False)]
    assert got == ["HEARTBEAT"] * 3 and gs.vehicle.heartbeats == 3


def test_command_acks_of_the_vehicle_are_queued() -> None:
    """COMMAND_ACKs feed the arming handshake (finding R4): the vehicle's, to us, even
    before its first HEARTBEAT; acks of other commands and for other stations are dropped."""
    gs = ml.GroundStation(None, target_system=7)
    vehicle = mavlink.MAVLink(None, 7, 1)
    other = mavlink.MAVLink(None, 9, 1)
    arm = mavlink.MAV_CMD_COMPONENT_ARM_DISARM

    def ack(src: mavlink.MAVLink, result: int, command: int = arm, target: int = 255) -> bytes:
        return bytes(src.command_ack_encode(command, result, 0, 0, target, 190).pack(src))

    gs.receive(ack(vehicle, mavlink.MAV_RESULT_TEMPORARILY_REJECTED), 1.0)
    gs.receive(ack(other, mavlink.MAV_RESULT_ACCEPTED), 1.1)  # not our vehicle
    gs.receive(ack(vehicle, mavlink.MAV_RESULT_ACCEPTED, target=42), 1.2)  # not for us
    gs.receive(ack(vehicle, mavlink.MAV_RESULT_ACCEPTED, command=176), 1.3)  # DO_SET_MODE
    gs.receive(ack(vehicle, mavlink.MAV_RESULT_ACCEPTED), 1.4)
    assert gs.take_acks(arm) == [(mavlink.MAV_RESULT_TEMPORARILY_REJECTED, 1.0),
                                 (mavlink.MAV_RESULT_ACCEPTED, 1.4)]
    assert gs.take_acks(arm) == []
