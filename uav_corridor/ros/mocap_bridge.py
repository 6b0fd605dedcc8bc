"""mocap_bridge: the MOCA room's Vicon UDP object stream -> one PoseStamped per object.

Listens on `bind_address:port` (default 127.0.0.1:51001, Vicon Tracker's default), publishes
`/mocap/<object>/pose` (frame `world`, MOCAP QoS) stamped at reception minus `latency_s`.
The socket is read in its own thread so a packet is published as soon as it arrives.
"""

from __future__ import annotations

import socket
import threading
from dataclasses import dataclass, field
from typing import Any

from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from rclpy.publisher import Publisher

from uav_corridor.mocap.stream import MocapStream, MocapStreamConfig, TrackedPose, ros_name
from uav_corridor.ros import qos, topics
from uav_corridor.ros.conversions.pose import measurement_to_pose
from uav_corridor.ros.diagnostics import DiagnosticsPublisher
from uav_corridor.ros.parameters import declare_config
from uav_corridor.ros.runner import run_node
from uav_corridor.util.config import param
from uav_corridor.util.health import Level

MAX_DATAGRAM_BYTES = 65535


@dataclass(frozen=True)
class MocapBridgeConfig:
    bind_address: str = param("127.0.0.1", "address the UDP socket binds to")
    port: int = param(51001, "UDP port of the Vicon object stream", min=1, max=65535)
    frame_id: str = param("world", "frame of the published poses")
    stream: MocapStreamConfig = field(default_factory=MocapStreamConfig)


class MocapBridge(Node):
    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__("mocap_bridge", **node_kwargs)
        self.config = declare_config(self, MocapBridgeConfig)
        self.stream = MocapStream(self.config.stream)
        self.diagnostics = DiagnosticsPublisher(self, status=self._status)
        self._pose_pubs: dict[str, Publisher] = {}
        self._lock = threading.Lock()
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.bind((self.config.bind_address, self.config.port))
        self._sock.settimeout(0.2)
        self._stop = threading.Event()
        self._reader = threading.Thread(target=self._read_loop, name="vicon-reader", daemon=True)
        self._reader.start()
        self.get_logger().info(
            f"listening for Vicon datagrams on {self.config.bind_address}:{self.config.port}")

    @property
    def port(self) -> int:
        return self._sock.getsockname()[1]

    def _read_loop(self) -> None:
        while not self._stop.is_set():
            try:
                data, (sender, _port) = self._sock.recvfrom(MAX_DATAGRAM_BYTES)
            except TimeoutError:
                continue
            except OSError:
                break  # socket closed on shutdown
            try:
                self._handle(data, sender)
            except Exception as exc:  # never let one datagram end the reader thread
                self.diagnostics.health.count("errors")
                self.get_logger().error(f"datagram handling failed: {exc!r}",
                                        throttle_duration_sec=5.0)

    def _handle(self, data: bytes, sender: str) -> None:
        now_s = self.get_clock().now().nanoseconds * 1e-9
        with self._lock:
            rejected_before = self._rejected()
            poses = self.stream.ingest(data, sender, now_s)
            rejected = self._rejected() > rejected_before
        for pose in poses:
            self._publish(pose)
        if rejected:
            counters = self.stream.counters
            self.get_logger().warn(
                f"dropping datagrams: {counters['malformed']} malformed, "
                f"{counters['rejected_sender']} from senders not allowed (last: {sender})",
                throttle_duration_sec=5.0)

    def _rejected(self) -> int:
        return self.stream.counters["malformed"] + self.stream.counters["rejected_sender"]

    def _publish(self, pose: TrackedPose) -> None:
        pub = self._pose_pubs.get(pose.name)
        if pub is None:
            pub = self.create_publisher(PoseStamped, topics.mocap_pose(ros_name(pose.name)),
                                        qos.MOCAP)
            self._pose_pubs[pose.name] = pub
        pub.publish(measurement_to_pose(pose.measurement, self.config.frame_id))

    def _status(self, now_s: float) -> tuple[Level, str, dict[str, str]]:
        with self._lock:
            values = {key: str(n) for key, n in sorted(self.stream.counters.items())}
            jitter = self.stream.interarrival_s
            if len(jitter):
                values["interarrival p50 (ms)"] = f"{jitter.percentile(50) * 1e3:.2f}"
                values["interarrival p99 (ms)"] = f"{jitter.percentile(99) * 1e3:.2f}"
            for name, stats in sorted(self.stream.objects.items()):
                values[f"{name} rate (Hz)"] = f"{stats.rate.rate_hz(now_s):.1f}"
                values[f"{name} occlusions"] = str(stats.occlusions)
                values[f"{name} stale"] = str(self.stream.object_stale(name, now_s))
            stale = self.stream.stale(now_s)
        if stale:
            return Level.STALE, "no Vicon data", values
        return Level.OK, "streaming", values

    def destroy_node(self) -> None:
        self._stop.set()
        self._sock.close()
        self._reader.join(timeout=1.0)
        super().destroy_node()


CONFIG = MocapBridgeConfig
NODE = MocapBridge


def main(args: list[str] | None = None) -> int:
    return run_node(MocapBridge, args)
