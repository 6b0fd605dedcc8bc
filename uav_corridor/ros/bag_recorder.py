"""bag_recorder: record topics to an MCAP bag in the rosbag2 layout (`uav_corridor.bag`).

Topics are chosen by name, regex or all; the graph is polled every `discovery_period_s` so
topics that appear later are recorded too, each with the type the graph reports and a
subscription QoS adapted to what its publishers offer. Messages arrive serialized (raw
subscriptions) and go straight to the recorder's writer thread. The bag is finished cleanly
when the node is destroyed (SIGINT / SIGTERM through `run_node`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.type_hash import TypeHash

from uav_corridor.bag import definitions, serialization, tf_static
from uav_corridor.bag.errors import BagError
from uav_corridor.bag.recorder import Recorder, TopicSelection
from uav_corridor.bag.writer import COMPRESSIONS, WriterOptions
from uav_corridor.ros.bag_qos import profiles_to_yaml, request_for_offers
from uav_corridor.ros.diagnostics import DiagnosticsPublisher
from uav_corridor.ros.parameters import declare_config
from uav_corridor.ros.sigint import run_node_owning_sigint
from uav_corridor.ros.static_frames import DEFAULT_CAMERA_MOUNT
from uav_corridor.util.config import param
from uav_corridor.util.health import Level


@dataclass(frozen=True)
class BagRecorderConfig:
    output: str = param("", "bag directory (or single .mcap file) to write; empty = "
                            "rosbag2_YYYY_MM_DD-HH_MM_SS in the working directory")
    topics: tuple[str, ...] = param((), "topics to record (always, even hidden ones)")
    regex: str = param("", "also record topics matching this regex (re.search)")
    exclude_regex: str = param("", "never record topics matching this regex (unless listed)")
    all_topics: bool = param(False, "record every topic the graph shows")
    include_hidden: bool = param(False, "with all_topics/regex, also record hidden topics")
    discovery_period_s: float = param(0.5, "period of the graph poll for new topics",
                                      min=0.01, unit="s")
    compression: str = param("zstd", "chunk compression", choices=tuple(COMPRESSIONS))
    chunk_size_bytes: int = param(1 << 20, "uncompressed size at which a chunk is written",
                                  min=1024, unit="bytes")
    max_chunk_age_s: float = param(1.0, "an open chunk older than this is written out (bounds "
                                        "what a hard kill loses)", min=0.01, unit="s")
    max_bag_size_bytes: int = param(0, "split to a new file at this size (0 = never)", min=0,
                                    unit="bytes")
    max_bag_duration_s: float = param(0.0, "split to a new file after this much log time "
                                           "(0 = never)", min=0.0, unit="s")
    max_queue_bytes: int = param(256 << 20, "messages waiting for the writer thread beyond this "
                                            "are dropped (counted)", min=1 << 20, unit="bytes")
    qos_depth: int = param(100, "history depth of each recording subscription", min=1)
    raw_subscriptions: bool = param(True, "take messages serialized, as DDS delivers them, "
                                          "and write those bytes (false: deserialize and "
                                          "serialize again, only to measure what raw saves)")
    gap_factor: float = param(3.0, "an interval longer than this many periods of a topic's "
                                   "measured rate is a gap (counted per topic)", min=1.0)
    gap_min_intervals: int = param(20, "intervals a topic needs before its gaps are judged",
                                   min=2)
    static_transforms: tuple[str, ...] = param(
        (DEFAULT_CAMERA_MOUNT,), "fixed transforms written once to /tf_static (tf2_msgs/"
        "TFMessage), each 'parent child x y z qx qy qz qw'; default: the camera mount")
    gap_exclude_regex: str = param(
        "/(rosout|parameter_events|diagnostics|phase|contact|tf_static)$", "topics whose "
        "gaps are not counted (event-driven ones; /diagnostics interleaves every node's)")


class BagRecorder(Node):
    """Subscribes (raw) to the selected topics and feeds a `bag.recorder.Recorder`."""

    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__("bag_recorder", **node_kwargs)
        self.config = c = declare_config(self, BagRecorderConfig)
        output = c.output or time.strftime("rosbag2_%Y_%m_%d-%H_%M_%S")
        self.recorder = Recorder(
            output, TopicSelection(c.topics, c.regex, c.exclude_regex, c.all_topics,
                                   c.include_hidden),
            WriterOptions(c.compression, c.chunk_size_bytes, c.max_chunk_age_s,
                          c.max_bag_size_bytes, c.max_bag_duration_s), c.max_queue_bytes,
            c.gap_factor, c.gap_min_intervals, c.gap_exclude_regex)
        self.diagnostics = DiagnosticsPublisher(self, status=self._status)
        self._recording: dict[str, Any] = {}
        self._skipped: set[str] = set()
        self._static = [tf_static.parse_transform(t) for t in c.static_transforms]
        self._timer = self.create_timer(c.discovery_period_s, self.discover)
        if self.recorder.selection.empty:
            self.get_logger().warn("nothing to record: set topics, regex or all_topics")
        else:
            self.get_logger().info(f"recording to {self.recorder.path}")
        # the first look at the graph once spinning, not in the constructor: the bag file is
        # created only where run_node handles Ctrl-C (a SIGINT during construction used to
        # escape it and leave a bag without summary)
        self._first_look = self.create_timer(0.01, self._discover_once)

    def _discover_once(self) -> None:
        self._first_look.cancel()
        self.discover()

    def discover(self) -> None:
        """Subscribe to every selected topic the graph shows that has a publisher."""
        for topic, types in self.get_topic_names_and_types():
            if not self.recorder.wants(topic) or topic in self._skipped:
                continue
            infos = self.get_publishers_info_by_topic(topic)
            if not infos:
                continue  # no offer to adapt to yet; look again at the next poll
            if len(set(types)) > 1:
                self.get_logger().warn(f"'{topic}' has several types {types}; "
                                       f"recording {types[0]}")
            try:
                cls = definitions.message_class(types[0])
                self.recorder.add_topic(topic, types[0],
                                        profiles_to_yaml([i.qos_profile for i in infos]),
                                        _hash(infos[0].topic_type_hash))
            except BagError as exc:
                self._skipped.add(topic)
                self.diagnostics.health.count("topics skipped")
                self.get_logger().warn(f"not recording '{topic}': {exc}")
                continue
            qos: QoSProfile = request_for_offers([i.qos_profile for i in infos],
                                                 self.config.qos_depth)
            raw = self.config.raw_subscriptions
            self._recording[topic] = self.create_subscription(
                cls, topic, lambda data, t=topic, r=raw: self._on_message(
                    t, data if r else serialization.serialize(data)), qos, raw=raw)
            self.get_logger().info(f"recording '{topic}' ({types[0]})")

    def _on_message(self, topic: str, data: bytes) -> None:
        now_ns = self.get_clock().now().nanoseconds
        if self._static:  # with the first message: the clock is running by then
            self._write_static(now_ns)
        try:
            if not self.recorder.record(topic, data, now_ns):
                self.diagnostics.health.count("messages dropped")
                self.get_logger().warn("writer queue full: dropping messages",
                                       throttle_duration_sec=5)
        except BagError as exc:
            self.diagnostics.health.count("write errors")
            self.get_logger().error(f"cannot write the bag: {exc}", throttle_duration_sec=5)
            return
        self.diagnostics.health.tick(topic, self.diagnostics.now_s())

    def _write_static(self, now_ns: int) -> None:
        transforms, self._static = self._static, []
        if tf_static.TOPIC in self.recorder.topics:
            return  # a publisher of the graph's own /tf_static is recorded instead
        self.recorder.add_topic(tf_static.TOPIC, tf_static.TYPE_NAME, tf_static.QOS_YAML,
                                tf_static.type_hash(), stamped=False)
        self.recorder.record(tf_static.TOPIC, tf_static.tf_message_cdr(transforms, now_ns),
                             now_ns)

    def _status(self, now_s: float) -> tuple[Level, str, dict[str, str]]:
        stats = self.recorder.stats()
        health = self.recorder.health()
        extra = {"topics": str(len(self.recorder.topics)), "written": str(stats.written),
                 **health.figures(), "dropped": str(stats.dropped),
                 "queued bytes": str(stats.queued_bytes),
                 "file": str(stats.files[-1]) if stats.files else ""}
        extra.update({f"gaps {line.split(':', 1)[0]}": line.split(": ", 1)[1]
                      for line in health.topic_lines()})
        if self.recorder.error is not None:
            return Level.ERROR, f"bag write failed: {self.recorder.error}", extra
        if self.recorder.selection.empty:
            return Level.WARN, "nothing to record (no topics, regex or all_topics)", extra
        if stats.dropped:
            return Level.WARN, f"{stats.dropped} messages dropped", extra
        return Level.OK, f"recording ({health.summary_line()})", extra

    def destroy_node(self) -> None:
        """Finish the bag (summary, metadata) before the node goes away."""
        stats = self.recorder.close()
        if stats.files:
            self.get_logger().info(f"wrote {stats.written} of {stats.received} received "
                                   f"messages to {self.recorder.path} ({stats.dropped} "
                                   "dropped by the writer queue); "
                                   f"{self.recorder.health().summary_line()}")
        super().destroy_node()


def _hash(type_hash: TypeHash) -> str:
    text = str(type_hash)
    return "" if text == "INVALID" else text


CONFIG = BagRecorderConfig
NODE = BagRecorder


def main(args: list[str] | None = None) -> int:
    return run_node_owning_sigint(BagRecorder, args)
