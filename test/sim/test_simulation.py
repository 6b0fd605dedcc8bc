"""The simulator core end to end over its real sockets: hover balance, sign conventions on
every axis for quad "+", quad "x" and hexa, failsafe, contacts, bad datagrams, repeatability."""

from __future__ import annotations

import math
import socket
from collections.abc import Callable, Iterator
from dataclasses import replace

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink
from scipy.spatial.transform import Rotation

from uav_corridor.common.platform import GRAVITY_M_S2
from uav_corridor.sim.config import RadioConfig, SimConfig
from uav_corridor.sim.simulation import Pacer, Simulation
from uav_corridor.sim.types import GroundTruth

DSM_PERIOD_S = 0.011


@pytest.fixture
def vicon_socket() -> Iterator[socket.socket]:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(2.0)
    yield sock
    sock.close()


@pytest.fixture
def make_sim(vicon_socket: socket.socket) -> Iterator[Callable[..., Simulation]]:
    sims: list[Simulation] = []

    def make(**changes: object) -> Simulation:
        base = SimConfig(real_time_factor=0.0, start_position_m=(0.0, 0.0, 1.0),
                         radio=RadioConfig(dsm2_port=0, mavlink_port=0))
        changes.setdefault("vicon", base.vicon)
        changes["vicon"] = replace(changes["vicon"], port=vicon_socket.getsockname()[1])
        config = replace(base, **changes)
        sims.append(Simulation(config, camera=False))
        return sims[-1]

    yield make
    for sim in sims:
        sim.close()


class Pilot:
    """Streams DSM frames every 11 ms of simulated time and collects the ground truth."""

    def __init__(self, sim: Simulation, tx: object) -> None:
        self.sim, self.tx = sim, tx
        self.hover = sim.platform.hover_thrust_fraction

    def fly(self, duration_s: float, **sticks: float) -> list[GroundTruth]:
        sticks.setdefault("thrust", self.hover)
        truth = []
        for _ in range(round(duration_s / DSM_PERIOD_S)):
            self.tx.send(**sticks)
            truth += [o.ground_truth for o in self.sim.run_for(DSM_PERIOD_S) if o.ground_truth]
        return truth

    def take_off_armed(self) -> None:
        self.fly(DSM_PERIOD_S, thrust=0.0)  # arm at low throttle
        assert self.sim.fc.armed


def euler(truth: GroundTruth) -> np.ndarray:
    """(yaw, pitch, roll) of base_link in the world."""
    return Rotation.from_quat(truth.orientation_xyzw).as_euler("ZYX")


@pytest.mark.parametrize(("platform", "fmt"), [
    ("micro_quad", "DSM2_2048_11MS"), ("micro_quad", "DSM2_1024_22MS"),
    ("micro_hexa", "DSM2_2048_11MS"), ("brushless_quad", "DSM2_2048_11MS"),
    ("brushless_hexa", "DSM2_1024_22MS")])
def test_hover_thrust_stream_balances_the_weight(make_sim: Callable[..., Simulation],
                                                 transmitter_factory: Callable,
                                                 platform: str, fmt: str) -> None:
    sim = make_sim(platform=platform, start_position_m=(0.0, 0.0, 3.0))
    pilot = Pilot(sim, transmitter_factory(sim.dsm_endpoint.port, fmt))
    pilot.take_off_armed()
    pilot.fly(2.0)  # motors spun up, transient gone (it sinks a little meanwhile)
    truth = pilot.fly(1.0)
    p = sim.platform
    dt = truth[-1].stamp_s - truth[0].stamp_s
    accel_z = (truth[-1].velocity_m_s[2] - truth[0].velocity_m_s[2]) / dt
    mean_vz = float(np.mean([t.velocity_m_s[2] for t in truth]))
    # m a = F - m g - c v: the thrust the motion reveals must balance m g
    thrust_n = p.mass_kg * (accel_z + GRAVITY_M_S2) + p.linear_drag_n_s_m[2] * mean_vz
    assert thrust_n / p.weight_n == pytest.approx(1.0, abs=0.02)
    assert abs(accel_z) < 0.02 * GRAVITY_M_S2
    rotor_n = sum(p.thrust_coefficient_n_s2 * w * w for w in truth[-1].rotor_speeds_rad_s)
    assert rotor_n / p.weight_n == pytest.approx(1.0, abs=0.02)
    assert 0.5 < truth[-1].position_m[2] < 3.0  # still in the air, touching nothing
    assert not sim.physics.contacts()


@pytest.mark.parametrize("platform", ["micro_quad", "brushless_quad", "micro_hexa"])
def test_every_axis_moves_the_vehicle_the_documented_way(
        make_sim: Callable[..., Simulation], transmitter_factory: Callable,
        platform: str) -> None:
    sim = make_sim(platform=platform)
    assert {"micro_quad": "quad_plus", "brushless_quad": "quad_x",
            "micro_hexa": "hexa"}[platform] == sim.platform.frame
    pilot = Pilot(sim, transmitter_factory(sim.dsm_endpoint.port))

    def manoeuvre(**sticks: float) -> tuple[GroundTruth, GroundTruth]:
        sim.reset()
        pilot.take_off_armed()
        start = pilot.fly(0.5)[-1]
        return start, pilot.fly(0.6, **sticks)[-1]

    start, end = manoeuvre(roll=0.15)  # positive roll banks right -> moves to -y
    assert euler(end)[2] > 0.1 and end.velocity_m_s[1] < -0.1
    assert abs(end.velocity_m_s[0]) < 0.3 * abs(end.velocity_m_s[1])
    start, end = manoeuvre(pitch=0.15)  # positive pitch noses down -> moves to +x
    assert euler(end)[1] > 0.1 and end.velocity_m_s[0] > 0.1
    assert abs(end.velocity_m_s[1]) < 0.3 * end.velocity_m_s[0]
    start, end = manoeuvre(yaw_rate=0.8)  # positive yaw rate turns left (counter-clockwise)
    assert end.angular_velocity_rad_s[2] > 0.5 and euler(end)[0] - euler(start)[0] > 0.2
    start, end = manoeuvre(thrust=min(0.9, 1.5 * pilot.hover))  # more thrust climbs
    assert end.velocity_m_s[2] > 0.3 and end.position_m[2] > start.position_m[2]


def test_mavlink_attitude_targets_fly_with_the_same_conventions(
        make_sim: Callable[..., Simulation]) -> None:
    sim = make_sim(platform="brushless_quad")
    gcs = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.setblocking(False)
    address = ("127.0.0.1", sim.mavlink_endpoint.port)
    ignore = (mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE
              | mavlink.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE)

    def send(roll_ned: float, pitch_ned: float, thrust: float, period_s: float = 0.01,
             duration_s: float = 0.01) -> GroundTruth | None:
        x, y, z, w = Rotation.from_euler("ZYX", [math.pi / 2, pitch_ned, roll_ned]).as_quat()
        last = None  # heading pi/2 in NED = east = the ENU start heading 0
        for _ in range(round(duration_s / period_s)):
            msg = gcs.set_attitude_target_encode(0, 1, 1, ignore, [w, x, y, z], 0, 0, 0.0,
                                                 thrust)
            sock.sendto(bytes(msg.pack(gcs)), address)
            for out in sim.run_for(period_s):
                last = out.ground_truth or last
        return last

    try:
        hover = sim.platform.hover_thrust_fraction
        send(0.0, 0.0, 0.0)
        arm = gcs.command_long_encode(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0,
                                      0, 0, 0, 0)
        sock.sendto(bytes(arm.pack(gcs)), address)
        send(0.0, 0.0, 0.0, duration_s=0.05)
        assert sim.fc.armed
        send(0.0, 0.0, hover, duration_s=0.5)
        right = send(0.15, 0.0, hover, duration_s=0.6)  # MAVLink roll right
        assert right.velocity_m_s[1] < -0.1 and euler(right)[2] > 0.1
        assert abs(euler(right)[0]) < 0.05  # heading held
        sim.reset()
        sock.sendto(bytes(arm.pack(gcs)), address)
        send(0.0, 0.0, 0.0, duration_s=0.05)
        forward = send(0.0, -0.15, hover, duration_s=0.6)  # MAVLink nose down (negative)
        assert forward.velocity_m_s[0] > 0.1 and euler(forward)[1] > 0.1
        replies = []
        while True:
            try:
                replies += gcs.parse_buffer(sock.recv(2048)) or []
            except BlockingIOError:
                break
        kinds = {m.get_type() for m in replies}
        assert {"HEARTBEAT", "ATTITUDE", "COMMAND_ACK"} <= kinds
        assert any(m.get_type() == "HEARTBEAT" and m.base_mode
                   & mavlink.MAV_MODE_FLAG_SAFETY_ARMED for m in replies)
    finally:
        sock.close()


def test_radio_silence_triggers_a_level_descent_and_disarm_on_touchdown(
        make_sim: Callable[..., Simulation], transmitter_factory: Callable) -> None:
    sim = make_sim()
    pilot = Pilot(sim, transmitter_factory(sim.dsm_endpoint.port))
    pilot.take_off_armed()
    pilot.fly(0.5, thrust=0.7)  # climb a little
    outputs = sim.run_for(0.19)  # silence shorter than the failsafe timeout
    assert not sim.fc.failsafe and sim.fc.armed
    outputs += sim.run_for(6.0)
    truths = [o.ground_truth for o in outputs if o.ground_truth]
    failsafe_truth = [t for t in truths if t.stamp_s > truths[0].stamp_s + 0.3]
    assert sim.fc.failsafe_count == 1 and not sim.fc.armed
    descending = [t for t in failsafe_truth if t.position_m[2] > 0.2]
    assert descending and all(abs(euler(t)[2]) < 0.05 and abs(euler(t)[1]) < 0.05
                              for t in descending)
    assert truths[-1].position_m[2] < 0.05  # on the floor
    floor_events = [e for o in outputs for e in o.contacts if e.kind == "room_floor"]
    assert len(floor_events) == 1  # touchdown at 0.1 g of descent: reported, once


def test_flying_into_a_wall_is_a_contact_event(make_sim: Callable[..., Simulation],
                                               transmitter_factory: Callable) -> None:
    sim = make_sim(start_position_m=(0.0, -2.5, 1.5))
    pilot = Pilot(sim, transmitter_factory(sim.dsm_endpoint.port))
    pilot.take_off_armed()
    events = []
    for _ in range(round(2.0 / DSM_PERIOD_S)):
        pilot.tx.send(roll=0.35, thrust=pilot.hover * 1.1)
        events += [e for o in sim.run_for(DSM_PERIOD_S) for e in o.contacts]
    walls = [e for e in events if e.kind == "room_wall"]
    assert walls, events
    hit = walls[0]
    assert hit.position_m[1] == pytest.approx(-4.0, abs=0.01)  # on the wall's surface
    assert hit.speed_m_s > 0.5 and hit.crash
    assert len(walls) == len({e.body for e in walls})  # debounced: one event per contact


def test_bad_datagrams_are_counted_and_the_vehicle_keeps_flying(
        make_sim: Callable[..., Simulation], transmitter_factory: Callable) -> None:
    sim = make_sim(start_position_m=(0.0, 0.0, 3.0))
    pilot = Pilot(sim, transmitter_factory(sim.dsm_endpoint.port))
    mav = transmitter_factory(sim.mavlink_endpoint.port)
    pilot.take_off_armed()
    pilot.fly(1.0)
    for k in range(60):
        pilot.tx.send(thrust=pilot.hover)
        pilot.tx.raw(b"\x00\x12\x01")  # truncated
        pilot.tx.raw(bytes(40))  # oversized
        pilot.tx.raw(bytes([0, 0x55]) + bytes(14))  # unknown system byte
        mav.raw(b"garbage" * (k % 3 + 1))  # not MAVLink
        mav.raw(b"\xfd\x09\x00\x00")  # a MAVLink 2 header cut short
        mav.raw(bytes(5000))  # oversized
        sim.run_for(DSM_PERIOD_S)
    c = sim.counters()
    assert c["dsm2 truncated"] == c["dsm2 oversized"] == c["dsm2 unknown_system"] == 60
    assert c["mavlink oversized"] == 60 and c["mavlink bad_data"] == 60
    assert c["mavlink truncated"] == 60 and c["mavlink commands"] == 0
    assert sim.fc.armed and not sim.fc.failsafe
    assert sim.fc._last.command.thrust == pytest.approx(pilot.hover, abs=2e-3)
    assert sim.physics.state()[0][2] > 1.0 and not sim.physics.contacts()


def test_only_configured_senders_are_obeyed(make_sim: Callable[..., Simulation],
                                            transmitter_factory: Callable) -> None:
    base = RadioConfig(dsm2_port=0, mavlink_port=0)
    sim = make_sim(radio=replace(base, allowed_senders=("10.9.8.7",)))
    pilot = Pilot(sim, transmitter_factory(sim.dsm_endpoint.port))
    pilot.fly(0.2, thrust=0.0)
    assert not sim.fc.armed and sim.counters()["dsm2 rejected_sender"] > 0


def test_vicon_packets_carry_the_ground_truth_within_the_noise(
        make_sim: Callable[..., Simulation], vicon_socket: socket.socket,
        decode_vicon: Callable, vicon_rotation: Callable) -> None:
    sim = make_sim(start_position_m=(1.0, -2.0, 0.0), start_yaw_rad=0.8)
    truth = {round(o.ground_truth.stamp_s * 100): o.ground_truth for o in sim.run_for(1.0)
             if o.ground_truth}
    config = sim.config.vicon
    received = 0
    while received < 90:
        frame, ((name, position, euler_xyz),) = decode_vicon(vicon_socket.recv(2048))
        received += 1
        true = truth[frame]  # frame n is the pose at t = n / 100 s
        assert name == "uav"
        assert np.all(np.abs(position - true.position_m) < 5 * config.position_noise_m)
        error = (Rotation.from_quat(true.orientation_xyzw).inv()
                 * vicon_rotation(euler_xyz)).magnitude()
        assert error < 5 * math.sqrt(3) * config.rotation_noise_rad
    assert sim.counters()["vicon sent"] >= 96  # 4 ms latency: the last ones still queued


def test_same_seed_same_trajectory_and_stream(make_sim: Callable[..., Simulation],
                                              transmitter_factory: Callable,
                                              vicon_socket: socket.socket) -> None:
    def run(seed: int) -> tuple[list[tuple], list[bytes]]:
        sim = make_sim(seed=seed, vicon=replace(SimConfig().vicon, drop_probability=0.05))
        pilot = Pilot(sim, transmitter_factory(sim.dsm_endpoint.port))
        pilot.take_off_armed()
        truth = pilot.fly(0.6, roll=0.1, yaw_rate=0.3)
        packets = []
        vicon_socket.settimeout(0.2)
        try:
            while True:
                packets.append(vicon_socket.recv(2048))
        except TimeoutError:
            pass
        sim.close()
        return [(t.position_m, t.orientation_xyzw) for t in truth], packets

    trajectory_a, packets_a = run(3)
    trajectory_b, packets_b = run(3)
    trajectory_c, packets_c = run(4)
    assert trajectory_a == trajectory_b and packets_a == packets_b
    assert trajectory_c == trajectory_a  # the noise never feeds back into the physics
    assert packets_c != packets_a


def test_reset_puts_the_vehicle_back_disarmed(make_sim: Callable[..., Simulation],
                                              transmitter_factory: Callable) -> None:
    sim = make_sim(start_position_m=(1.0, 2.0, 0.0))
    pilot = Pilot(sim, transmitter_factory(sim.dsm_endpoint.port))
    pilot.take_off_armed()
    pilot.fly(0.5, thrust=0.8, roll=0.2)
    t = sim.time_s
    sim.reset()
    pos, _, vel, _ = sim.physics.state()
    rest = sim.platform.body_size_m[2] / 2
    assert pos == pytest.approx((1.0, 2.0, rest)) and vel == pytest.approx((0, 0, 0))
    assert not sim.fc.armed and sim.time_s == t and sim.resets == 1
    assert not any(o.contacts for o in sim.run_for(0.3))  # resting contact is no event


@pytest.mark.parametrize(("changes", "match"), [
    ({"control_rate_hz": 300.0}, "control_rate_hz 300 Hz does not divide physics_rate_hz"),
    ({"ground_truth_rate_hz": 70.0}, "ground_truth_rate_hz 70 Hz does not divide"),
    ({"clock_rate_hz": 3000.0}, "clock_rate_hz 3000 Hz does not divide"),
])
def test_rates_must_divide_the_physics_rate(make_sim: Callable[..., Simulation],
                                            changes: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        make_sim(**changes)


def test_malformed_vectors_are_rejected() -> None:
    with pytest.raises(ValueError, match="start_position_m needs 3 values"):
        SimConfig(start_position_m=(1.0, 2.0))
    with pytest.raises(ValueError, match=r"camera\.offset_m needs 3 values"):
        replace(SimConfig().camera, offset_m=(0.1,))


def test_vicon_rate_must_divide_the_physics_rate(make_sim: Callable[..., Simulation]) -> None:
    with pytest.raises(ValueError, match=r"vicon\.rate_hz 120 Hz does not divide"):
        make_sim(vicon=replace(SimConfig().vicon, rate_hz=120.0))


def test_pacer_holds_the_real_time_factor() -> None:
    now = [100.0]
    sleeps: list[float] = []

    def sleep(s: float) -> None:
        sleeps.append(s)
        now[0] += s

    pacer = Pacer(2.0, clock=lambda: now[0], sleep=sleep)
    pacer.wait(0.0)
    pacer.wait(0.0008)  # 0.4 ms ahead: not worth a wake-up yet (min_sleep_s 0.5 ms)
    assert sleeps == []
    pacer.wait(1.0)  # 1 s simulated at rtf 2 = 0.5 s wall
    assert sleeps == [pytest.approx(0.5)]
    now[0] += 1.0  # fell 1 s behind: re-anchor instead of bursting
    pacer.wait(1.1)
    pacer.wait(1.3)
    assert sleeps[-1] == pytest.approx(0.1)
    free = Pacer(0.0, clock=lambda: now[0], sleep=sleep)
    free.wait(0.0)
    free.wait(50.0)
    assert len(sleeps) == 2


def test_a_dead_renderer_leaves_the_simulation_flying(vicon_socket: socket.socket,
                                                     tcp_port: int) -> None:
    base = SimConfig(real_time_factor=0.0, radio=RadioConfig(dsm2_port=0, mavlink_port=0))
    config = replace(base, vicon=replace(base.vicon, port=vicon_socket.getsockname()[1]),
                     camera=replace(base.camera, video_port=tcp_port, lockstep=True))
    with Simulation(config) as sim:
        frames = [o.frame for o in sim.run_for(0.2) if o.frame is not None]
        assert frames and sim.camera is not None
        sim.camera._process.kill()
        sim.camera._process.wait()
        t = sim.time_s
        sim.run_for(0.2)
        assert sim.time_s == pytest.approx(t + 0.2)
        assert sim.camera is None and "renderer process died" in sim.camera_error
