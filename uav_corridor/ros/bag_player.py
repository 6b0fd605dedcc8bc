"""bag_player: publish a recorded MCAP bag with its original topics, types, QoS and timing.

The schedule (rate, loop, start offset, topic filter, remapping, /clock ticks) comes from
`uav_corridor.bag.player.Playback`; a playback thread sleeps until each event is due and
publishes the recorded CDR bytes as they are (no deserialization). /clock carries the bag time
so consumers run with `use_sim_time`. Damage found in the bag (see `uav_corridor.bag.reader`)
is logged, counted in /diagnostics and kept in `problems`; what could be recovered is played.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from typing import Any

from rclpy.node import Node
from rclpy.qos import ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from uav_corridor.bag import definitions
from uav_corridor.bag.errors import BagError
from uav_corridor.bag.player import Playback, PlaybackEvent, PlaybackOptions, ReadAhead
from uav_corridor.ros import qos, topics
from uav_corridor.ros.bag_qos import offer_for_recorded, profiles_from_yaml
from uav_corridor.ros.diagnostics import DiagnosticsPublisher
from uav_corridor.ros.parameters import declare_config
from uav_corridor.ros.sigint import run_node_owning_sigint
from uav_corridor.util.config import param
from uav_corridor.util.health import Level

#: Read ahead in the bag only while the next event is due later than this [s].
READ_MARGIN_S = 0.003


@dataclass(frozen=True)
class BagPlayerConfig:
    bag_path: str = param("", "bag directory or .mcap file to play (required)")
    rate: float = param(1.0, "playback speed factor (0 = as fast as possible)", min=0.0)
    loop: bool = param(False, "start again at the end of the bag")
    start_offset_s: float = param(0.0, "skip this much of the bag's beginning", min=0.0,
                                  unit="s")
    topics: tuple[str, ...] = param((), "recorded topics to play (empty = all)")
    remap: tuple[str, ...] = param((), "topic remappings /from:=/to (recorded names)")
    publish_clock: bool = param(True, "publish /clock with the bag time (the bag's own "
                                      "/clock is then not played)")
    clock_period_s: float = param(0.01, "bag-time period of /clock messages", min=0.0001,
                                  unit="s")
    delay_s: float = param(0.5, "wait after creating the publishers before playing, so "
                                "subscribers are discovered", min=0.0, unit="s")
    exit_when_done: bool = param(True, "shut the node's context down at the end of the bag")
    reliability_override: str = param(
        "", "offer this reliability on every topic instead of the recorded one ('' = as "
            "recorded); 'reliable' also serves reliable subscribers (RViz's default) the "
            "topics recorded best effort (mocap, camera)", choices=("", "reliable",
                                                                    "best_effort"))


class BagPlayer(Node):
    """Publishes a bag from a playback thread (rclpy publishers are thread-safe)."""

    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__("bag_player", **node_kwargs)
        self.config = c = declare_config(self, BagPlayerConfig)
        options = PlaybackOptions(c.rate, c.loop, c.start_offset_s, c.topics, c.remap,
                                  c.clock_period_s if c.publish_clock else 0.0)
        self.diagnostics = DiagnosticsPublisher(self, status=self._status)
        self.published = 0
        self.completed = False  # the whole bag was played (not stopped, not failed)
        self.started_at_s = float("nan")  # time.monotonic() when playback started
        self.finished = threading.Event()
        self._stop = threading.Event()
        self.playback: Playback | None = None
        if not c.bag_path:
            self.get_logger().warn("nothing to play: set bag_path (-p bag_path:=FILE.mcap)")
            self.finished.set()
            return
        self.playback = Playback(c.bag_path, options)
        self._outputs: dict[str, Any] = {}
        for warning in self.playback.reader.warnings:
            self.diagnostics.health.count("topics skipped")
            self.get_logger().warn(warning)
        for topic in self.playback.topics:
            self._create_publisher(topic.target, topic.type_name, topic.offered_qos_profiles)
        self._clock_pub = (self.create_publisher(Clock, topics.CLOCK, qos.CLOCK)
                           if c.publish_clock else None)
        for problem in self.playback.problems:
            self.get_logger().error(f"damaged bag: {problem}")
        self._thread = threading.Thread(target=self._play, name="bag-player", daemon=True)
        self._thread.start()

    @property
    def problems(self) -> list[str]:
        return self.playback.problems if self.playback else []

    def _create_publisher(self, topic: str, type_name: str, qos_yaml: str) -> None:
        cls = definitions.message_class(type_name)  # Playback kept installed types only
        try:
            profile = offer_for_recorded(profiles_from_yaml(qos_yaml))
        except BagError as exc:
            self.get_logger().warn(f"'{topic}': {exc}; offering the default QoS")
            profile = offer_for_recorded([])
        if self.config.reliability_override:
            profile.reliability = ReliabilityPolicy[self.config.reliability_override.upper()]
        self._outputs[topic] = self.create_publisher(cls, topic, profile)
        self.get_logger().info(f"playing {definitions.normalize_type_name(type_name)} on "
                               f"'{topic}'")

    def _play(self) -> None:
        assert self.playback is not None
        if self._stop.wait(self.config.delay_s):
            self.finished.set()
            return
        start_s = self.started_at_s = time.monotonic()
        ahead = ReadAhead(self.playback.events())
        try:
            while (event := ahead.pop()) is not None:
                if self.config.rate > 0:
                    due_s = start_s + event.due_s
                    ahead.fill(lambda due_s=due_s: due_s - time.monotonic() > READ_MARGIN_S)
                    wait_s = due_s - time.monotonic()
                    if wait_s > 0 and self._stop.wait(wait_s):
                        return
                elif self._stop.is_set():
                    return
                self._publish(event)
                if self.config.rate > 0 and event.message is not None:
                    self.diagnostics.health.sample(
                        "lateness ms", (time.monotonic() - due_s) * 1e3)
            self.completed = True
        except Exception as exc:  # rcl raises its own errors once the context is shut down
            if not self._stop.is_set():
                self.get_logger().error(f"playback stopped: {exc}")
        finally:
            self.finished.set()
        for problem in self.problems[len(self.playback.summary.problems):]:
            self.get_logger().error(f"damaged bag: {problem}")
        lateness = self.diagnostics.health.windows.get("lateness ms")
        timing = (f" (publish lateness p50 {lateness.percentile(50):.2f} ms, p99 "
                  f"{lateness.percentile(99):.2f} ms)" if lateness is not None and len(lateness)
                  else "")
        self.get_logger().info(f"played {self.published} messages{timing}")
        if self.config.exit_when_done and not self._stop.is_set():
            self.context.try_shutdown()

    def _publish(self, event: PlaybackEvent) -> None:
        if event.message is None:
            if self._clock_pub is not None:
                sec, nanosec = divmod(event.bag_time_ns, 1_000_000_000)
                clock = Clock()
                clock.clock.sec, clock.clock.nanosec = sec, nanosec
                self._clock_pub.publish(clock)
            return
        pub = self._outputs.get(event.topic)
        if pub is None:
            return
        pub.publish(event.message.data)
        self.published += 1
        self.diagnostics.health.tick(event.topic, self.diagnostics.now_s())

    def _status(self, now_s: float) -> tuple[Level, str, dict[str, str]]:
        extra = {"published": str(self.published), "bag": self.config.bag_path}
        if self.playback is None:
            return Level.WARN, "nothing to play (no bag_path)", extra
        if self.problems:
            return Level.ERROR, f"damaged bag: {self.problems[0]}", extra
        return Level.OK, "done" if self.finished.is_set() else "playing", extra

    def destroy_node(self) -> None:
        self._stop.set()
        if self.playback is not None:
            self._thread.join(timeout=5.0)
        super().destroy_node()


CONFIG = BagPlayerConfig
NODE = BagPlayer


def main(args: list[str] | None = None) -> int:
    return run_node_owning_sigint(BagPlayer, args)
