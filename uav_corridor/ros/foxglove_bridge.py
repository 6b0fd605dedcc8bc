"""foxglove_bridge: the graph's topics served live over the Foxglove WebSocket protocol.

Built on `foxglove-sdk`. Each selected topic (`topics_regex` / `exclude_regex`, polled every
`discovery_period_s`) is advertised with its `ros2msg` schema (the rosbag2 text of
`bag.definitions`) and `cdr` encoding; a raw subscription opens only while a client
subscribes to it, and the CDR bytes DDS delivers go out as they are (no deserialization).
Also served: /tf_static (the camera mount), /tf (world -> base_link from the odometry) and
/foxglove/truth_offset (the camera's true y_r, z_r), see `ros/foxglove_served.py`; the
server time is the node clock (sim time under `use_sim_time`). Binds 127.0.0.1 by default:
the protocol has no authentication. config/foxglove/corridor_demo.json is the demo layout.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import foxglove
from foxglove import Capability, Channel, Schema
from nav_msgs.msg import Odometry
from rclpy.node import Node

from uav_corridor.bag import definitions, serialization, tf_static
from uav_corridor.bag.errors import BagConfigError, BagError
from uav_corridor.bag.recorder import is_hidden
from uav_corridor.common.corridor import CorridorParams
from uav_corridor.ros import foxglove_served as served
from uav_corridor.ros import qos as project_qos
from uav_corridor.ros.bag_qos import request_for_offers
from uav_corridor.ros.diagnostics import DiagnosticsPublisher
from uav_corridor.ros.parameters import declare_config
from uav_corridor.ros.sigint import run_node_owning_sigint
from uav_corridor.ros.static_frames import DEFAULT_CAMERA_MOUNT
from uav_corridor.ros.wakeup import Wakeup
from uav_corridor.sim.config import CameraConfig
from uav_corridor.util.config import param
from uav_corridor.util.health import Level


@dataclass(frozen=True)
class FoxgloveBridgeConfig:
    host: str = param("127.0.0.1", "address the WebSocket server binds (0.0.0.0 opens it to "
                                   "the network; the protocol has no authentication)")
    port: int = param(8765, "WebSocket port (0 = any free port)", min=0, max=65535)
    topics_regex: str = param(".", "serve the topics matching this regex (re.search)")
    exclude_regex: str = param("^/(rosout|parameter_events)$", "never serve these topics")
    discovery_period_s: float = param(0.5, "period of the graph poll", min=0.01, unit="s")
    time_period_s: float = param(0.1, "period of the server-time broadcast", min=0.01,
                                 unit="s")
    static_transforms: tuple[str, ...] = param(
        (DEFAULT_CAMERA_MOUNT,), "transforms served on /tf_static, each 'parent child x y z "
        "qx qy qz qw'")
    odometry_topic: str = param("/state/odometry", "odometry served as /tf (world -> "
                                                   "base_link); empty = no /tf")
    truth_topic: str = param("/sim/ground_truth", "ground truth for /foxglove/truth_offset; "
                                                  "empty = none")
    camera_offset_m: tuple[float, ...] = param(CameraConfig().offset_m,
                                               "camera position in base_link", unit="m")
    layout: str = param("", "a Foxglove layout (JSON): /diagnostics names its topics that are "
                            "not served (`layout missing`); empty = no check")
    corridor: CorridorParams = field(default_factory=CorridorParams)


class FoxgloveBridge(Node):
    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__("foxglove_bridge", **node_kwargs)
        self.config = c = declare_config(self, FoxgloveBridgeConfig)
        try:
            self._include, self._exclude = re.compile(c.topics_regex), re.compile(
                c.exclude_regex or "(?!)")
        except re.error as exc:
            raise BagConfigError(f"bad topic regex: {exc}") from None
        self._static = [tf_static.parse_transform(t) for t in c.static_transforms]
        self._corridor = c.corridor.geometry()
        self._layout_topics = (served.layout_topics(json.loads(Path(c.layout).read_text()))
                               if c.layout else set())
        self.diagnostics = DiagnosticsPublisher(self, status=self._status)
        self._wake = Wakeup(self, self._reconcile)  # no guard condition: EventsExecutor
        self.listener = served.Listener(self._wake.trigger)
        self._fox_context = foxglove.Context()
        self.server = foxglove.start_server(
            name="uav_corridor", host=c.host, port=c.port, capabilities=[Capability.Time],
            server_listener=self.listener, context=self._fox_context)
        self.port = self.server.port
        self.channels: dict[str, Channel] = {}
        self._subs: dict[str, Any] = {}
        self.forwarded = 0
        self._derived: dict[str, tuple[str, Any]] = {}  # channel topic -> (ROS topic, make)
        if self._static:
            self._advertise(tf_static.TOPIC, tf_static.TYPE_NAME, tf_static.definition())
        if c.odometry_topic:
            self._advertise(served.TF_TOPIC, tf_static.TYPE_NAME, tf_static.definition())
            self._derived[served.TF_TOPIC] = (c.odometry_topic, served.odometry_tf)
        if c.truth_topic:
            self.channels[served.TRUTH_TOPIC] = Channel(
                served.TRUTH_TOPIC, schema=served.TRUTH_SCHEMA, context=self._fox_context)
            self._derived[served.TRUTH_TOPIC] = (c.truth_topic, lambda m: served.truth_json(
                m, self._corridor, c.camera_offset_m))
        self.create_timer(c.discovery_period_s, self.discover)
        self.create_timer(c.time_period_s, lambda: self.server.broadcast_time(
            self.get_clock().now().nanoseconds))
        self.get_logger().info(f"Foxglove WebSocket server on ws://{c.host}:{self.port}")

    def _advertise(self, topic: str, type_name: str, definition: str) -> None:
        self.channels[topic] = Channel(
            topic, schema=Schema(name=type_name, encoding="ros2msg", data=definition.encode()),
            message_encoding="cdr", context=self._fox_context)

    def _wanted(self, topic: str) -> bool:
        return (topic not in self.channels and not is_hidden(topic)
                and bool(self._include.search(topic)) and not self._exclude.search(topic))

    def discover(self) -> None:
        """Advertise every selected topic the graph shows (once it has a publisher)."""
        for topic, types in self.get_topic_names_and_types():
            if not self._wanted(topic) or not self.count_publishers(topic):
                continue
            try:
                self._advertise(topic, types[0], definitions.message_definition(types[0]))
            except BagError as exc:
                self.get_logger().warn(f"not serving '{topic}': {exc}", once=True)
        self._reconcile()

    def _reconcile(self) -> None:
        """Open the subscriptions clients need, close the others; send /tf_static to new
        subscribers."""
        new = self.listener.take_new()
        static = self.channels.get(tf_static.TOPIC)
        if static is not None and static.id() in new:
            stamp = self.get_clock().now().nanoseconds
            static.log(tf_static.tf_message_cdr(self._static, stamp), log_time=stamp)
        needed = {t for t, ch in self.channels.items() if ch.has_sinks()}
        needed = {self._derived[t][0] if t in self._derived else t for t in needed}
        for topic in set(self._subs) - needed:
            self.destroy_subscription(self._subs.pop(topic))
        for topic in needed - set(self._subs):
            self._subscribe(topic)

    def _subscribe(self, topic: str) -> None:
        types = dict(self.get_topic_names_and_types()).get(topic)
        if not types:
            return  # a derived channel's source is not there (yet)
        try:
            cls = definitions.message_class(types[0])
        except BagError:
            return
        offers = [i.qos_profile for i in self.get_publishers_info_by_topic(topic)]
        self._subs[topic] = self.create_subscription(
            cls, topic, lambda data, t=topic: self._forward(t, data),
            request_for_offers(offers, 10) if offers else project_qos.STATE, raw=True)

    def _forward(self, topic: str, data: bytes) -> None:
        now = self.get_clock().now().nanoseconds
        channel = self.channels.get(topic)
        if channel is not None and channel.has_sinks():
            channel.log(data, log_time=now)
            self.forwarded += 1
        for name, (source, make) in self._derived.items():
            derived = self.channels[name]
            if source == topic and derived.has_sinks():
                derived.log(make(serialization.deserialize(data, Odometry)), log_time=now)
                self.forwarded += 1

    def _status(self, now_s: float) -> tuple[Level, str, dict[str, str]]:
        extra = {"port": str(self.port), "clients": str(self.listener.clients),
                 "advertised": str(len(self.channels)), "subscribed": str(len(self._subs)),
                 "forwarded": str(self.forwarded)}
        if self._layout_topics:
            extra["layout missing"] = " ".join(sorted(self._layout_topics - set(self.channels)))
        return Level.OK, f"serving ws://{self.config.host}:{self.port}", extra

    def destroy_node(self) -> None:
        self.server.stop()
        super().destroy_node()


CONFIG = FoxgloveBridgeConfig
NODE = FoxgloveBridge


def main(args: list[str] | None = None) -> int:
    return run_node_owning_sigint(FoxgloveBridge, args)
