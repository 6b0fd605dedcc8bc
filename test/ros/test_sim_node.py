"""sim_node in-process (and once as its own process): /clock, ground truth, the Vicon stream,
the DSM2 receiver, /sim/reset, contacts, camera topics, diagnostics."""

from __future__ import annotations

import socket
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import CameraInfo, Image
from std_srvs.srv import Trigger

from uav_corridor.common.command import AttitudeThrustCommand
from uav_corridor.protocols import dsm
from uav_corridor.protocols.rc import StickMapping
from uav_corridor.ros import qos, topics
from uav_corridor.ros.sim_node import SimNode
from uav_corridor.ros.testing import node_parameters
from uav_corridor.util.paths import config_file

#: the Vicon object stream as a numpy record: header, one item header, one object
VICON_RECORD = np.dtype([("frame", "<u4"), ("items", "u1"), ("item_id", "u1"),
                         ("size", "<u2"), ("name", "S24"), ("mm", "<f8", 3),
                         ("rot", "<f8", 3)])


def stamp_s(stamp: Any) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


@pytest.fixture
def vicon_socket() -> Iterator[socket.socket]:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.setblocking(False)
    yield sock
    sock.close()


@pytest.fixture
def start_node(ros_context: Any, executor: Any, vicon_socket: socket.socket
               ) -> Callable[..., SimNode]:
    def start(**overrides: Any) -> SimNode:
        overrides = {"vicon__port": vicon_socket.getsockname()[1], "radio__dsm2_port": 0,
                     "radio__mavlink_port": 0, "camera__enabled": False, **overrides}
        node = SimNode(context=ros_context,
                       parameter_overrides=node_parameters("sim_node", **overrides))
        executor.add_node(node)
        return node

    return start


@pytest.fixture
def probe(ros_context: Any, executor: Any) -> Any:
    import rclpy

    node = rclpy.create_node("probe", context=ros_context)
    executor.add_node(node)
    return node


def collect(node: Any, msg_type: type, topic: str, profile: Any) -> list[Any]:
    received: list[Any] = []
    node.create_subscription(msg_type, topic, received.append, profile)
    return received


def drain(sock: socket.socket) -> list[bytes]:
    out = []
    while True:
        try:
            out.append(sock.recv(4096))
        except BlockingIOError:
            return out


def test_ground_truth_and_contact_conversions() -> None:
    from uav_corridor.ros.conversions.odometry import ground_truth_to_odometry
    from uav_corridor.ros.conversions.sim import contact_to_point
    from uav_corridor.sim.types import ContactEvent, GroundTruth

    facing_north = tuple(Rotation.from_euler("z", np.pi / 2).as_quat())
    truth = GroundTruth(12.25, (1.0, 2.0, 3.0), facing_north, (0.0, 0.5, -0.1),
                        (0.01, 0.02, 0.3), (100.0,) * 4, True)
    msg = ground_truth_to_odometry(truth)
    assert (msg.header.frame_id, msg.child_frame_id) == ("world", "base_link")
    assert stamp_s(msg.header.stamp) == pytest.approx(12.25)
    linear, angular = msg.twist.twist.linear, msg.twist.twist.angular
    # flying north while facing north = forward in base_link (nav_msgs: twist in child frame)
    assert (linear.x, linear.y, linear.z) == pytest.approx((0.5, 0.0, -0.1))
    assert (angular.x, angular.y, angular.z) == pytest.approx((0.01, 0.02, 0.3))
    assert msg.pose.pose.position.z == 3.0 and not any(msg.pose.covariance)
    point = contact_to_point(ContactEvent(1.5, "room_wall_ymin_0", "room_wall",
                                          (0.2, -4.0, 1.0), 1.2, 3.0, True))
    assert point.header.frame_id == "world" and point.point.y == -4.0
    assert stamp_s(point.header.stamp) == pytest.approx(1.5)


def test_clock_ground_truth_and_vicon_agree(start_node: Callable[..., SimNode], probe: Any,
                                            vicon_socket: socket.socket,
                                            spin_until: Callable[..., bool]) -> None:
    node = start_node(start_position_m=[1.0, -0.5, 0.0], start_yaw_rad=0.4)
    clock = collect(probe, Clock, topics.CLOCK, qos.CLOCK)
    truth = collect(probe, Odometry, topics.SIM_GROUND_TRUTH, qos.STATE)
    packets: list[bytes] = []

    def enough() -> bool:
        packets.extend(drain(vicon_socket))
        return len(truth) >= 60 and len(packets) >= 60

    assert spin_until(enough, 20)
    times = [stamp_s(c.clock) for c in clock]
    assert times == sorted(times) and times[-1] > 0.5
    assert all(m.header.frame_id == "world" and m.child_frame_id == "base_link" for m in truth)
    rest_z = node.sim.platform.body_size_m[2] / 2
    by_stamp = {round(stamp_s(m.header.stamp) * 100): m for m in truth}
    sigma_p = node.config.vicon.position_noise_m
    sigma_r = node.config.vicon.rotation_noise_rad
    matched = 0
    for data in packets:
        assert len(data) == 1024  # Tracker-style padding
        record = np.frombuffer(data[:VICON_RECORD.itemsize], VICON_RECORD)[0]
        assert (record["items"], record["item_id"], record["size"]) == (1, 0, 72)
        assert record["name"].rstrip(b"\0") == b"uav"
        odom = by_stamp.get(int(record["frame"]))
        if odom is None:
            continue
        matched += 1
        p = odom.pose.pose.position
        assert (p.x, p.y, p.z) == pytest.approx((1.0, -0.5, rest_z), abs=1e-3)
        assert np.all(np.abs(record["mm"] / 1000 - (p.x, p.y, p.z)) < 5 * sigma_p)
        q = odom.pose.pose.orientation
        vicon = Rotation.from_euler("XYZ", record["rot"])  # intrinsic X, Y, Z = Rx Ry Rz
        error = (Rotation.from_quat([q.x, q.y, q.z, q.w]).inv() * vicon).magnitude()
        assert error < 5 * np.sqrt(3) * sigma_r
    assert matched >= 50


def test_dsm_stream_arms_and_flies_and_reset_brings_it_back(
        start_node: Callable[..., SimNode], probe: Any, executor: Any,
        spin_until: Callable[..., bool]) -> None:
    node = start_node()
    truth = collect(probe, Odometry, topics.SIM_GROUND_TRUTH, qos.STATE)
    sticks, fmt = StickMapping(), dsm.DsmFormat.DSM2_2048_11MS
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    address = ("127.0.0.1", node.sim.dsm_endpoint.port)

    def send(thrust: float) -> None:
        us = sticks.command_to_us(AttitudeThrustCommand(0.0, 0.0, 0.0, 0.0, thrust, True))
        for frame in dsm.encode_frames({c: dsm.PX4.to_count(v, 11) for c, v in us.items()},
                                       fmt):
            sock.sendto(frame, address)

    try:
        def armed() -> bool:
            send(0.0)
            return node.sim.fc.armed

        assert spin_until(armed, 10)

        def climbed() -> bool:
            send(0.7)
            return bool(truth) and truth[-1].pose.pose.position.z > 0.3

        assert spin_until(climbed, 20)
        assert truth[-1].twist.twist.linear.z > 0  # body z is up at level attitude
        client = probe.create_client(Trigger, topics.SRV_SIM_RESET)
        assert client.wait_for_service(timeout_sec=5)
        future = client.call_async(Trigger.Request())
        assert spin_until(future.done, 10)
        assert future.result().success
        truth.clear()
        assert spin_until(lambda: len(truth) > 3, 10)
        assert truth[-1].pose.pose.position.z < 0.05 and not node.sim.fc.armed
    finally:
        sock.close()


def test_bad_datagrams_show_in_diagnostics_and_contacts_are_published(
        start_node: Callable[..., SimNode], probe: Any,
        spin_until: Callable[..., bool]) -> None:
    node = start_node(start_position_m=[0.0, 0.0, 0.4])  # drops onto the floor
    contacts = collect(probe, PointStamped, topics.SIM_CONTACT, qos.STATE)
    diagnostics = collect(probe, DiagnosticArray, topics.DIAGNOSTICS, qos.DIAGNOSTICS)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        for data in (b"\x00", bytes(17), bytes([0, 0x33]) + bytes(14)):
            sock.sendto(data, ("127.0.0.1", node.sim.dsm_endpoint.port))
        sock.sendto(b"junk", ("127.0.0.1", node.sim.mavlink_endpoint.port))

        def reported() -> bool:
            if not diagnostics or not contacts:
                return False
            values = {kv.key: kv.value for kv in diagnostics[-1].status[0].values}
            return values.get("dsm2 truncated") == "1" and values.get("mavlink bad_data") == "1"

        assert spin_until(reported, 15)
    finally:
        sock.close()
    status = diagnostics[-1].status[0]
    values = {kv.key: kv.value for kv in status.values}
    assert values["dsm2 oversized"] == "1" and values["dsm2 unknown_system"] == "1"
    assert values["armed"] == "False" and values["radio link"] == "none"
    assert status.level == b"\x00" and status.name == "sim_node"
    assert contacts[0].header.frame_id == "world"
    assert contacts[0].point.z == pytest.approx(0.0, abs=1e-3)  # on the floor's surface
    assert node.sim.time_s > 0.3  # still running


def test_camera_images_match_the_camera_model(start_node: Callable[..., SimNode],
                                              probe: Any, tcp_port: int,
                                              spin_until: Callable[..., bool]) -> None:
    node = start_node(camera__enabled=True, camera__publish_images=True,
                      camera__video_port=tcp_port)
    images = collect(probe, Image, topics.SIM_CAMERA_IMAGE, qos.SENSOR_DATA)
    infos = collect(probe, CameraInfo, topics.SIM_CAMERA_INFO, qos.SENSOR_DATA)
    assert spin_until(lambda: len(images) >= 3 and len(infos) >= 3, 30)
    image, info = images[-1], infos[-1]
    assert (image.width, image.height, image.encoding) == (320, 240, "bgr8")
    assert image.header.frame_id == info.header.frame_id == "camera_optical_frame"
    assert list(info.k) == pytest.approx([200.0, 0, 159.5, 0, 200.0, 119.5, 0, 0, 1])
    assert node.sim.camera.url == f"http://127.0.0.1:{tcp_port}/stream.mjpg"
    assert len(set(bytes(image.data))) > 10  # a rendered scene, not a blank


@pytest.mark.slow
def test_runs_as_its_own_process_and_rejects_bad_parameters(
        node_process: Callable[..., Any], ros_context: Any, executor: Any, probe: Any,
        spin_until: Callable[..., bool], udp_port: int) -> None:
    bad = node_process("sim_node", "-p", "control_rate_hz:=300.0")
    assert spin_until(lambda: not bad.alive(), 30)
    output = bad.output()
    assert bad.stop() == 2
    assert "error: ValueError: control_rate_hz 300 Hz does not divide physics_rate_hz" in output
    assert "Traceback" not in output
    proc = node_process("sim_node", "--params-file", str(config_file("sim_node.yaml")),
                        "-p", "camera.enabled:=false", "-p", f"vicon.port:={udp_port}",
                        "-p", "radio.dsm2_port:=0", "-p", "radio.mavlink_port:=0",
                        "-r", "__ns:=/lab")
    truth = collect(probe, Odometry, "/lab/sim/ground_truth", qos.STATE)
    assert spin_until(lambda: len(truth) > 5 or not proc.alive(), 30), proc.output()
    assert proc.alive(), proc.output()
    output = proc.output()
    assert proc.stop() == 0, output
