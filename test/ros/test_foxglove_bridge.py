"""foxglove_bridge seen from a plain WebSocket client (websocket-client, the Foxglove
protocol by hand): advertised channels with ros2msg schemas, two topics subscribed and their
CDR decoded, /tf_static, the truth offsets, diagnostics, the 127.0.0.1 bind."""

from __future__ import annotations

import json
import struct
import threading
from collections.abc import Iterator
from typing import Any

import pytest
import websocket
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.serialization import deserialize_message

from uav_corridor.bag import definitions, tf_static
from uav_corridor.ros import foxglove_served, qos
from uav_corridor.ros.foxglove_bridge import FoxgloveBridge
from uav_corridor.ros.static_frames import DEFAULT_CAMERA_MOUNT
from uav_corridor.ros.testing import node_parameters
from uav_corridor.sim.config import SimConfig
from uav_corridor.tools.samples.messages import pose_message
from uav_corridor.util.health import Level

SUBPROTOCOL = "foxglove.sdk.v1"  # what foxglove-sdk's server speaks (Foxglove's protocol)


class Client:
    """A WebSocket client reading the server's JSON and binary frames on a thread."""

    def __init__(self, port: int) -> None:
        self.ws = websocket.create_connection(f"ws://127.0.0.1:{port}",
                                              subprotocols=[SUBPROTOCOL], timeout=30)
        self.json: list[dict[str, Any]] = []
        self.data: dict[int, list[tuple[int, bytes]]] = {}  # subscription -> (time, payload)
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self) -> None:
        while True:
            try:
                frame = self.ws.recv()
            except (websocket.WebSocketException, OSError):
                return
            if isinstance(frame, str):
                self.json.append(json.loads(frame))
            elif frame[0] == 0x01:  # message data: op, u32 subscription, u64 log time, payload
                sub, log_ns = struct.unpack_from("<IQ", frame, 1)
                self.data.setdefault(sub, []).append((log_ns, bytes(frame[13:])))

    def channels(self) -> dict[str, dict[str, Any]]:
        return {c["topic"]: c for m in list(self.json) if m.get("op") == "advertise"
                for c in m["channels"]}

    def subscribe(self, **ids: int) -> None:
        self.ws.send(json.dumps({"op": "subscribe", "subscriptions": [
            {"id": sub, "channelId": channel} for sub, channel in ids.values()]}))

    def close(self) -> None:
        self.ws.close()


@pytest.fixture
def bridge(executor: Any) -> Iterator[FoxgloveBridge]:
    node = FoxgloveBridge(context=executor.context, parameter_overrides=node_parameters(
        "foxglove_bridge", port=0, discovery_period_s=0.1))
    executor.add_node(node)
    yield node
    executor.remove_node(node)
    node.destroy_node()


def test_two_topics_subscribed_arrive_as_decodable_cdr(executor: Any, spin_until: Any,
                                                        bridge: FoxgloveBridge) -> None:
    source = Node("fox_source", context=executor.context)
    executor.add_node(source)
    poses = source.create_publisher(PoseStamped, "/mocap/uav/pose", qos.MOCAP)
    odometry = source.create_publisher(Odometry, "/state/odometry", qos.STATE)
    client = Client(bridge.port)
    try:
        assert spin_until(lambda: {"/mocap/uav/pose", "/state/odometry", "/tf_static"}
                          <= set(client.channels()), 20)
        channels = client.channels()
        pose_channel = channels["/mocap/uav/pose"]
        assert (pose_channel["encoding"], pose_channel["schemaEncoding"]) == ("cdr", "ros2msg")
        assert pose_channel["schemaName"] == "geometry_msgs/msg/PoseStamped"
        assert pose_channel["schema"] == definitions.message_definition(
            "geometry_msgs/msg/PoseStamped")
        client.subscribe(pose=(1, pose_channel["id"]),
                         odom=(2, channels["/state/odometry"]["id"]),
                         static=(3, channels["/tf_static"]["id"]))
        sent: list[PoseStamped] = []

        def both_arrived() -> bool:
            i = len(sent)
            sent.append(pose_message(i, 1_000_000_000 + i))
            poses.publish(sent[-1])
            odom = Odometry()
            odom.pose.pose.position.x = float(i)
            odometry.publish(odom)
            return len(client.data.get(1, [])) >= 3 and len(client.data.get(2, [])) >= 3

        assert spin_until(both_arrived, 30)
        got = [deserialize_message(p, PoseStamped) for _, p in client.data[1]]
        assert all(m in sent for m in got) and len(set(map(str, got))) == len(got)
        xs = [deserialize_message(p, Odometry).pose.pose.position.x for _, p in client.data[2]]
        assert xs == sorted(xs) and all(x == int(x) for x in xs)  # reliable, in order
        assert spin_until(lambda: 3 in client.data, 10)
        (_, static), *_ = client.data[3]
        assert tf_static.read_tf_message(static) == [tf_static.parse_transform(
            DEFAULT_CAMERA_MOUNT)]
        assert spin_until(lambda: bridge.listener.clients == 1 and bridge.forwarded >= 6, 10)
    finally:
        client.close()
    # nobody watches any more: the bridge closes its ROS subscriptions
    assert spin_until(lambda: not bridge._subs, 20)


def test_truth_offsets_and_tf_are_derived_while_subscribed(executor: Any, spin_until: Any,
                                                            bridge: FoxgloveBridge) -> None:
    source = Node("fox_truth", context=executor.context)
    executor.add_node(source)
    truth = source.create_publisher(Odometry, "/sim/ground_truth", qos.STATE)
    odometry = source.create_publisher(Odometry, "/state/odometry", qos.STATE)
    client = Client(bridge.port)
    corridor = SimConfig().corridor.geometry()
    try:
        assert spin_until(lambda: {foxglove_served.TRUTH_TOPIC, foxglove_served.TF_TOPIC}
                          <= set(client.channels()), 20)
        channels = client.channels()
        client.subscribe(truth=(5, channels[foxglove_served.TRUTH_TOPIC]["id"]),
                         tf=(6, channels[foxglove_served.TF_TOPIC]["id"]))
        odom = Odometry()
        odom.header.frame_id, odom.child_frame_id = "world", "base_link"
        odom.pose.pose.position.x, odom.pose.pose.position.y = 6.0, 0.25
        odom.pose.pose.position.z, odom.pose.pose.orientation.w = 1.25, 1.0

        def arrived() -> bool:
            truth.publish(odom)
            odometry.publish(odom)
            return bool(client.data.get(5)) and bool(client.data.get(6))

        assert spin_until(arrived, 30)
        values = json.loads(client.data[5][0][1])
        expected = foxglove_served.truth_offset(odom, corridor, SimConfig().camera.offset_m)
        assert values == pytest.approx(expected)
        assert values["y_r"] == pytest.approx(0.25 / corridor.half_width_m)
        (transform,) = tf_static.read_tf_message(client.data[6][0][1])
        assert (transform.parent_frame, transform.child_frame) == ("world", "base_link")
        assert transform.translation_m == (6.0, 0.25, 1.25)
    finally:
        client.close()


def test_binds_loopback_by_default_and_reports_on_diagnostics(bridge: FoxgloveBridge) -> None:
    assert bridge.config.host == "127.0.0.1"
    level, message, values = bridge._status(0.0)
    assert level == Level.OK
    assert f"ws://127.0.0.1:{bridge.port}" in message
    assert values["port"] == str(bridge.port) and values["clients"] == "0"


@pytest.mark.slow
def test_the_node_process_serves_and_stops_cleanly(node_process: Any, tcp_port: int) -> None:
    """`ros2 run uav_corridor foxglove_bridge` (here: the same entry point as a process)."""
    import time

    proc = node_process("foxglove_bridge", "-p", f"port:={tcp_port}")
    deadline = time.monotonic() + 60
    client = None
    while client is None and time.monotonic() < deadline and proc.alive():
        try:
            client = Client(tcp_port)
        except (ConnectionError, OSError, websocket.WebSocketException):
            time.sleep(0.2)  # not listening yet
    assert client is not None, proc.output()
    try:
        assert "/tf_static" in _wait_for(lambda: client.channels(), 30)
    finally:
        client.close()
    assert proc.stop() == 0, proc.output()


def _wait_for(get: Any, timeout_s: float) -> Any:
    import time

    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = get()
        if value:
            return value
        time.sleep(0.05)
    return get()
