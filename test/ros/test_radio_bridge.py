"""radio_bridge in-process: DSM2 frames and MAVLink messages on the wire, nothing before the
first command, failsafe frames, the MAVLink arming handshake against the sim's vehicle, and
the MAVLink input path on real ArduCopter telemetry."""

from __future__ import annotations

import socket
import time
from typing import Any

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink
from rclpy.node import Node
from sensor_msgs.msg import Joy

from uav_corridor.common.command import AttitudeThrustCommand
from uav_corridor.control.radio import OutputReason
from uav_corridor.protocols import dsm, dsm_stream
from uav_corridor.protocols import mavlink as ml
from uav_corridor.protocols.rc import StickMapping
from uav_corridor.ros import qos, topics
from uav_corridor.ros.conversions.command import command_to_joy
from uav_corridor.ros.radio_bridge import RadioBridge
from uav_corridor.ros.testing import node_parameters
from uav_corridor.util.paths import DataNotFoundError, require_shared_data

CMD = AttitudeThrustCommand(0.0, 0.15, -0.1, 0.5, 0.62, True)


class Receiver:
    """A UDP socket standing in for the vehicle's radio."""

    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.port = self.sock.getsockname()[1]
        self.datagrams: list[bytes] = []

    def drain(self) -> int:
        while True:
            try:
                self.datagrams.append(self.sock.recv(4096))
            except BlockingIOError:
                return len(self.datagrams)


def independent_counts(frame: bytes, bits: int) -> dict[int, int]:
    """From the frame layout: 2 header bytes, 7 big-endian words, 0xFFFF empty."""
    out = {}
    for k in range(7):
        word = (frame[2 + 2 * k] << 8) | frame[3 + 2 * k]
        if word != 0xFFFF:
            shift = bits
            out[(word >> shift) & (0x3F if bits == 10 else 0x0F)] = word & ((1 << bits) - 1)
    return out


def px4_count(us: float, bits: int) -> float:
    """PX4's decode us = v * 0.583 + 903 (11-bit; 1.166 for 10-bit) solved for v."""
    return (us - 903.0) / (0.583 if bits == 11 else 1.166)


@pytest.fixture
def publisher(ros_context: Any, executor: Any) -> Any:
    node = Node("test_commander", context=ros_context)
    executor.add_node(node)
    return node.create_publisher(Joy, topics.COMMAND, qos.COMMAND)


def start(executor: Any, ros_context: Any, **overrides: Any) -> RadioBridge:
    node = RadioBridge(context=ros_context,
                       parameter_overrides=node_parameters("radio_bridge", **overrides))
    executor.add_node(node)
    return node


def stream_commands(spin_until: Any, pub: Any, cmd: AttitudeThrustCommand, duration_s: float,
                    until: Any = None) -> None:
    end = time.monotonic() + duration_s

    def step() -> bool:
        pub.publish(command_to_joy(cmd))
        return (until is not None and until()) or time.monotonic() > end

    spin_until(step, duration_s + 5.0)


@pytest.mark.parametrize("fmt", ["dsm2_1024_22ms", "dsm2_2048_11ms"])
def test_dsm2_frames_carry_the_commanded_channels(fmt: str, ros_context: Any, executor: Any,
                                                  spin_until: Any, publisher: Any) -> None:
    rx = Receiver()
    bridge = start(executor, ros_context, dsm2_port=rx.port, dsm2_format=fmt)
    bits = dsm.DsmFormat.from_name(fmt).bits
    # start-up: nothing before the first command (finding R10: a bridge restarted in flight
    # must not disarm the vehicle; its receiver failsafe covers the silence)
    withheld = bridge.diagnostics.health.counters
    assert spin_until(lambda: withheld["periods without a command"] >= 5, 5.0)
    assert rx.drain() == 0 and bridge.failsafe
    assert bridge.diagnostics.report().message.startswith("no command yet")
    sticks = StickMapping()
    # commands: after the slew limit settles every channel is the commanded value +- 1 count
    stream_commands(spin_until, publisher, CMD, 1.0)
    rx.drain()
    assert not bridge.failsafe
    frame = rx.datagrams[-1]
    assert len(frame) == 16 and frame[1] == dsm.DsmFormat.from_name(fmt).system
    got = independent_counts(frame, bits)
    expected = sticks.command_to_us(CMD)
    assert set(expected) <= set(got)
    for channel, us in expected.items():
        assert abs(got[channel] - px4_count(us, bits)) <= 1.0, channel
    # the same frames through the PX4-style stream decoder (the receiver's side)
    period = dsm.DsmFormat.from_name(fmt).period_s
    stream = dsm_stream.serial_schedule(rx.datagrams, period)  # PX4 locks after ~31 frames
    decoder, results = dsm_stream.decode_capture(stream)
    assert results and decoder.bits == bits and decoder.channel_count == 7
    decoded = results[-1].spektrum_us
    for channel, us in expected.items():
        assert abs(decoded[channel] - us) <= 1.2  # one count is 0.583 / 1.166 us
    # silence in flight: failsafe frames of a level, slow descent, still armed, once the slew
    # limit has brought the sticks there (a few frames; more when a loaded machine bunches
    # the timer's frames together, each then moving the sticks less)
    descent = AttitudeThrustCommand(0.0, 0.0, 0.0, 0.0, 0.9 * CMD.thrust, True)
    target = {ch: px4_count(us, bits) for ch, us in sticks.command_to_us(descent).items()}

    def settled() -> bool:
        rx.drain()
        last = independent_counts(rx.datagrams[-1], bits)
        return bridge.failsafe and all(abs(last[ch] - v) <= 1.0 for ch, v in target.items())

    assert spin_until(settled, 5.0), independent_counts(rx.datagrams[-1], bits)
    last = independent_counts(rx.datagrams[-1], bits)
    assert last[sticks.arm_channel] > px4_count(sticks.centre_us, bits)
    assert bridge.diagnostics.report().values["failsafe frames count"] != "0"


def test_non_finite_commands_are_never_sent(ros_context: Any, executor: Any,
                                            spin_until: Any, publisher: Any) -> None:
    rx = Receiver()
    bridge = start(executor, ros_context, dsm2_port=rx.port)
    bad = Joy(axes=[float("nan"), 0.0, 0.0, 0.5], buttons=[1])
    end = time.monotonic() + 0.4

    def step() -> bool:
        publisher.publish(bad)
        return time.monotonic() > end

    spin_until(step, 5.0)
    assert bridge.diagnostics.health.counters["rejected commands"] > 0
    assert rx.drain() == 0 and bridge.failsafe  # no command was ever taken: nothing sent
    publisher.publish(command_to_joy(AttitudeThrustCommand(0.0, 0.0, 0.0, 0.0, 0.0, False)))
    assert spin_until(lambda: rx.drain() > 0, 5.0)  # a finite one is
    arm = StickMapping().arm_channel
    assert all(independent_counts(f, 11)[arm] < 700 for f in rx.datagrams)


def _parse(datagrams: list[bytes]) -> list[Any]:
    parser = mavlink.MAVLink(None, 1, 1)
    parser.robust_parsing = True
    out = []
    for d in datagrams:
        out += parser.parse_buffer(d) or []
    return out


@pytest.mark.parametrize("message", ["set_attitude_target", "manual_control"])
def test_mavlink_messages_decode_to_the_command(message: str, ros_context: Any,
                                                executor: Any, spin_until: Any,
                                                publisher: Any) -> None:
    rx = Receiver()
    bridge = start(executor, ros_context, protocol="mavlink",
                   mavlink_url=f"udpout:127.0.0.1:{rx.port}", mavlink_message=message)
    stream_commands(spin_until, publisher, CMD, 1.3)
    rx.drain()
    msgs = _parse(rx.datagrams)
    kinds = [m.get_type() for m in msgs]
    assert "BAD_DATA" not in kinds  # every CRC valid
    assert kinds.count("HEARTBEAT") >= 1
    assert [m.param1 for m in msgs if m.get_type() == "COMMAND_LONG"][-1] == 1.0  # armed
    setpoints = [m for m in msgs if m.get_type() == message.upper()]
    assert len(setpoints) > 20
    last = setpoints[-1]
    if message == "set_attitude_target":
        cmd = ml.attitude_target_to_command(last, 0.0, True)
        assert (cmd.roll_rad, cmd.pitch_rad, cmd.yaw_rate_rad_s, cmd.thrust) == \
            pytest.approx((CMD.roll_rad, CMD.pitch_rad, CMD.yaw_rate_rad_s, CMD.thrust),
                          abs=2e-3)
    else:
        sticks = StickMapping()
        assert (last.y, last.x, last.z) == (round(1000 * CMD.roll_rad / sticks.max_tilt_rad),
                                            round(1000 * CMD.pitch_rad / sticks.max_tilt_rad),
                                            round(1000 * CMD.thrust))
    # silence in flight: level setpoints, held at the mean thrust for failsafe_hold_s, then
    # at 0.9 x it; no disarm command
    n = rx.drain()
    descending = OutputReason.DESCENT.value
    assert spin_until(lambda: bridge.output_log.reason == descending and rx.drain() > n + 5,
                      5.0)
    tail = _parse(rx.datagrams[n:])
    assert not any(m.get_type() == "COMMAND_LONG" and m.param1 == 0.0 for m in tail)
    final = [m for m in tail if m.get_type() == message.upper()][-1]
    thrust = final.thrust if message == "set_attitude_target" else final.z / 1000.0
    assert thrust == pytest.approx(0.9 * CMD.thrust, abs=2e-3)


@pytest.mark.realdata
def test_mavlink_input_reads_real_arducopter_telemetry(ros_context: Any, executor: Any,
                                                       spin_until: Any) -> None:
    try:
        path = require_shared_data("mavlink", "flight.tlog")
    except DataNotFoundError as exc:
        pytest.skip(str(exc))
    port = Receiver().port  # a free port number
    bridge = start(executor, ros_context, protocol="mavlink",
                   mavlink_url=f"udpin:127.0.0.1:{port}", target_system=0)
    chunks = list(ml.replay_bytes(path, chunk_bytes=1024))
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
        for i, chunk in enumerate(chunks):
            tx.sendto(chunk, ("127.0.0.1", port))
            if i % 64 == 63:  # flow control: at most ~64 datagrams in flight
                spin_until(lambda i=i: bridge.link.datagrams_received >= i - 32, 10.0)
    assert spin_until(lambda: bridge.link.datagrams_received >= len(chunks), 10.0)
    values = bridge.diagnostics.report().values
    assert values["type"] == "MAV_TYPE_QUADROTOR"
    assert values["autopilot"] == "MAV_AUTOPILOT_ARDUPILOTMEGA"
    assert values["vehicle"] == "1/1" and values["heartbeats"] == "1047"
    assert values["bad_data_chunks"] == "1314"
    assert values["link"] in ("connected", "lost")
    assert bridge.mavlink.station.target_system == 1  # learnt from the vehicle


class SimVehicle(Receiver):
    """The sim's MAVLink vehicle (refusing the first arm requests) behind a UDP socket:
    pumped from the test's spin loop, HEARTBEATs at 10 Hz of wall time."""

    def __init__(self, refuse_arms: int) -> None:
        super().__init__()
        from uav_corridor.sim.mavlink_vehicle import MavlinkVehicle

        self.vehicle = MavlinkVehicle(StickMapping(), refuse_arms=refuse_arms)
        self._last_heartbeat = 0.0

    def pump(self) -> None:
        from uav_corridor.sim.mavlink_vehicle import VehicleStatus

        while True:
            try:
                data, addr = self.sock.recvfrom(4096)
            except BlockingIOError:
                break
            self.vehicle.feed(data, addr, time.monotonic())
        station = self.vehicle.ground_station
        if station is None:
            return
        while self.vehicle.replies:
            self.sock.sendto(self.vehicle.replies.pop(0), station)
        if time.monotonic() - self._last_heartbeat > 0.1:
            self._last_heartbeat = time.monotonic()
            status = VehicleStatus(0.0, (0.0, 0.0, 0.0, 1.0), (0.0, 0.0, 0.0),
                                   self.vehicle._arm_request, False)
            self.sock.sendto(self.vehicle.heartbeat(status), station)


def test_mavlink_arming_is_retried_until_the_vehicle_reports_armed(
        ros_context: Any, executor: Any, spin_until: Any, publisher: Any) -> None:
    """Finding R4: the vehicle refuses the first two arm requests (TEMPORARILY_REJECTED, as
    failing pre-arm checks do); the bridge sends ARM_DISARM again until its HEARTBEAT says
    armed, and says so on vehicle/arming."""
    from std_msgs.msg import String

    sim = SimVehicle(refuse_arms=2)
    bridge = start(executor, ros_context, protocol="mavlink",
                   mavlink_url=f"udpout:127.0.0.1:{sim.port}", arming__retry_s=0.1)
    reports: list[str] = []
    listener = Node("test_arming_listener", context=ros_context)
    executor.add_node(listener)
    listener.create_subscription(String, topics.VEHICLE_ARMING,
                                 lambda m: reports.append(m.data), qos.PHASES)
    idle = AttitudeThrustCommand(0.0, 0.0, 0.0, 0.0, 0.0, True)

    def step() -> bool:
        publisher.publish(command_to_joy(idle))
        sim.pump()
        return bool(reports) and reports[-1] == "armed"

    assert spin_until(step, 20.0), (reports, sim.vehicle.counters)
    assert sim.vehicle.counters["arm_refused"] == 2
    assert sim.vehicle.counters["arm_requests"] >= 3
    values = bridge.diagnostics.report().values
    assert int(values["arm retries"]) >= 2 and int(values["arm acks rejected"]) == 2
    assert int(values["arm acks accepted"]) >= 1 and values["vehicle arming"] == "armed"
    assert "arming" in reports  # the request was pending while the vehicle refused


def test_mavlink_arming_gives_up_after_its_timeout(ros_context: Any, executor: Any,
                                                   spin_until: Any, publisher: Any) -> None:
    sim = SimVehicle(refuse_arms=1000)
    bridge = start(executor, ros_context, protocol="mavlink",
                   mavlink_url=f"udpout:127.0.0.1:{sim.port}", arming__retry_s=0.1,
                   arming__timeout_s=1.0)
    idle = AttitudeThrustCommand(0.0, 0.0, 0.0, 0.0, 0.0, True)

    def step() -> bool:
        publisher.publish(command_to_joy(idle))
        sim.pump()
        return bridge.mavlink.arming(bridge.now_s()).value == "refused"

    assert spin_until(step, 20.0), sim.vehicle.counters
    sent = sim.vehicle.counters["arm_requests"]
    assert 3 <= sent <= 15  # retried at retry_s for timeout_s, then no more
    end = time.monotonic() + 0.5
    spin_until(lambda: step() and time.monotonic() > end, 5.0)
    assert sim.vehicle.counters["arm_requests"] == sent
