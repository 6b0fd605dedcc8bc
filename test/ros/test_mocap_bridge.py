"""mocap_bridge in-process and as its own process: datagrams in, PoseStamped out."""

from __future__ import annotations

import itertools
import socket
import struct
from collections.abc import Callable
from typing import Any

import pytest
from geometry_msgs.msg import PoseStamped

from uav_corridor.ros import qos
from uav_corridor.ros.mocap_bridge import MocapBridge
from uav_corridor.ros.testing import node_parameters, spin_for
from uav_corridor.util.paths import config_file


def vicon_datagram(frame: int, objects: list[tuple[str, tuple[float, ...]]]) -> bytes:
    """Independent encoder of the Vicon object stream (from the published layout)."""
    out = struct.pack("<IB", frame, len(objects))
    for name, values in objects:
        out += struct.pack("<BH", 0, 72) + name.encode().ljust(24, b"\0")
        out += struct.pack("<6d", *values)
    return out


class Sender:
    def __init__(self, port: int) -> None:
        self.port = port
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)

    def send(self, data: bytes) -> None:
        self.sock.sendto(data, ("127.0.0.1", self.port))


def collect(node: Any, topic: str) -> list[PoseStamped]:
    received: list[PoseStamped] = []
    node.create_subscription(PoseStamped, topic, received.append, qos.MOCAP)
    return received


@pytest.fixture
def bridge(ros_context: Any, executor: Any, udp_port: int) -> MocapBridge:
    node = MocapBridge(context=ros_context,
                       parameter_overrides=node_parameters("mocap_bridge", port=udp_port))
    executor.add_node(node)
    return node


def test_datagrams_become_exactly_the_expected_poses(
        bridge: MocapBridge, ros_context: Any, executor: Any,
        spin_until: Callable[..., bool]) -> None:
    import rclpy

    probe = rclpy.create_node("probe", context=ros_context)
    executor.add_node(probe)
    uav, wand = collect(probe, "/mocap/uav/pose"), collect(probe, "/mocap/wand/pose")
    sender = Sender(bridge.port)
    warmup = itertools.count(1)

    def discovered() -> bool:  # the bridge creates a publisher with each object's first pose
        sender.send(vicon_datagram(next(warmup), [("uav", (1000, 0, 500, 0, 0, 0)),
                                                  ("wand", (1000, 0, 500, 0, 0, 0))]))
        return bool(uav) and bool(wand)

    assert spin_until(discovered, 30)
    spin_for(executor, 0.3)  # let the warm-up traffic drain
    uav.clear()
    wand.clear()
    frame = next(warmup) + 1
    sender.send(vicon_datagram(frame, [("uav", (1500.0, -250.0, 1200.0, 0.0, 0.0, 0.0)),
                                       ("wand", (0, 0, 0, 0, 0, 0))]))  # wand occluded
    sender.send(vicon_datagram(frame, [("uav", (9, 9, 9, 0, 0, 0))]))  # duplicate frame
    sender.send(vicon_datagram(frame + 1, [("uav", (1, 2, 3, 0, 0, 0))])[:-7])  # truncated
    sender.send(vicon_datagram(frame + 2, [("uav", (1600.0, -250.0, 1200.0, 0.0, 0.0, 0.0)),
                                           ("wand", (10.0, 20.0, 30.0, 0.0, 0.0, 0.0))]))
    assert spin_until(lambda: len(uav) >= 2 and len(wand) >= 1, 10)
    assert [(m.pose.position.x, m.pose.position.y, m.pose.position.z) for m in uav] == [
        pytest.approx((1.5, -0.25, 1.2)), pytest.approx((1.6, -0.25, 1.2))]
    assert len(wand) == 1
    assert (wand[0].pose.position.x, wand[0].pose.position.z) == pytest.approx((0.01, 0.03))
    assert all(m.header.frame_id == "world" for m in uav + wand)
    assert uav[1].header.stamp.sec * 10**9 + uav[1].header.stamp.nanosec >= \
        uav[0].header.stamp.sec * 10**9 + uav[0].header.stamp.nanosec
    counters = bridge.stream.counters
    assert counters["duplicate"] == 1 and counters["malformed"] == 1
    assert counters["occluded"] == 1


def test_runs_as_its_own_process_with_ros_arguments(
        node_process: Callable[..., Any], ros_context: Any, executor: Any,
        spin_until: Callable[..., bool], udp_port: int) -> None:
    """`uav-corridor run mocap_bridge --ros-args -p ...`: the parameters take effect."""
    import rclpy

    proc = node_process("mocap_bridge", "--params-file", str(config_file("mocap_bridge.yaml")),
                        "-p", f"port:={udp_port}", "-p", "frame_id:=vicon_room",
                        "-r", "__ns:=/lab")
    probe = rclpy.create_node("probe", context=ros_context)
    executor.add_node(probe)
    poses = collect(probe, "/lab/mocap/uav/pose")
    sender = Sender(udp_port)
    frame = itertools.count(1)

    def received() -> bool:
        sender.send(vicon_datagram(next(frame), [("uav", (100.0, 200.0, 300.0, 0, 0, 0))]))
        return bool(poses) or not proc.alive()

    assert spin_until(received, 30), proc.output()
    assert proc.alive(), proc.output()
    assert poses[0].header.frame_id == "vicon_room"
    assert (poses[0].pose.position.x, poses[0].pose.position.z) == pytest.approx((0.1, 0.3))
    assert proc.stop() == 0, proc.output()
