"""camera_node: a V4L2 device, network stream, video file or image directory -> Image + CameraInfo.

The capture thread (`camera.grabber.FrameGrabber`) reads the source, stamps each frame at
capture with the node clock (sim time under use_sim_time) and keeps only the newest; a
`ros.wakeup.Wakeup` wakes the executor, which processes (rectify / resize / encoding) and
publishes that frame, so a slow consumer drops frames instead of queueing them. A lost live
source is reopened with exponential back-off and reported on /diagnostics; the node never
exits on its own.
"""

from __future__ import annotations

import collections
import threading
from dataclasses import dataclass, field
from typing import Any

import cv2
from rclpy.node import Node
from rclpy.time import Time
from sensor_msgs.msg import CameraInfo, Image

from uav_corridor.camera.calibration import load_camera_info
from uav_corridor.camera.grabber import (
    Backoff,
    EventKind,
    FrameGrabber,
    GrabberEvent,
    GrabberState,
)
from uav_corridor.camera.processing import FrameFormatError, ImageProcessor, ProcessingOptions
from uav_corridor.camera.sources import CaptureOptions, open_source, parse_source
from uav_corridor.common.camera_model import CameraModel
from uav_corridor.ros import qos, topics
from uav_corridor.ros.conversions.image import array_to_image, model_to_camera_info
from uav_corridor.ros.diagnostics import DiagnosticsPublisher
from uav_corridor.ros.parameters import declare_config
from uav_corridor.ros.runner import run_node
from uav_corridor.ros.wakeup import Wakeup
from uav_corridor.util.config import param
from uav_corridor.util.health import Level

_EVENT_COUNTERS = {EventKind.OPENED: "opened", EventKind.OPEN_FAILED: "open failures",
                   EventKind.LOST: "lost", EventKind.UNREADABLE: "unreadable files",
                   EventKind.ENDED: "ended"}


@dataclass(frozen=True)
class CameraNodeConfig:
    source: str = param("http://127.0.0.1:8090/stream.mjpg",
                        "V4L2 index or /dev/video path, stream URL, video file, image "
                        "directory or glob")
    camera_info_url: str = param("package://uav_corridor/config/camera.yaml",
                                 "camera_info YAML: package://, file:// URL or plain path")
    frame_id: str = param("camera_optical_frame", "frame_id of the published headers")
    rate_hz: float = param(30.0, "publication rate of image sequences and video files "
                                 "(0: a video's own rate); live sources set their own",
                           min=0.0, max=1000.0, unit="Hz")
    loop: bool = param(True, "start files and image sequences again at their end")
    reopen_initial_s: float = param(0.5, "first wait before reopening a lost or unopenable "
                                         "source (doubles up to reopen_max_s)",
                                    min=0.01, max=60.0, unit="s")
    reopen_max_s: float = param(5.0, "longest wait between reopen attempts",
                                min=0.01, max=600.0, unit="s")
    capture: CaptureOptions = field(default_factory=CaptureOptions)
    output: ProcessingOptions = field(default_factory=ProcessingOptions)


class CameraNode(Node):
    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__("camera_node", **node_kwargs)
        self.config = cfg = declare_config(self, CameraNodeConfig)
        cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_ERROR)  # back-off spam
        self.spec = parse_source(cfg.source)
        self.camera: CameraModel = load_camera_info(cfg.camera_info_url)
        self.processor = ImageProcessor(self.camera, cfg.output)
        self.diagnostics = DiagnosticsPublisher(self, status=self._status)
        health = self.diagnostics.health
        for key in ("published", "dropped", "failed", *_EVENT_COUNTERS.values()):
            health.count(key, 0)
        self._image_pub = self.create_publisher(Image, topics.CAMERA_IMAGE, qos.SENSOR_DATA)
        self._info_pub = self.create_publisher(CameraInfo, topics.CAMERA_INFO, qos.SENSOR_DATA)
        self._info_cache: tuple[CameraModel, CameraInfo] | None = None
        self._events: collections.deque[GrabberEvent] = collections.deque(maxlen=100)
        self._last_error = ""
        self._last_seq = 0
        self._sizes_seen: set[tuple[int, int]] = set()
        self._wake = Wakeup(self, self._on_wake)  # not a guard condition: EventsExecutor
        self._wake_lock = threading.Lock()
        self._closing = False
        self.grabber = FrameGrabber(
            open_source(self.spec, cfg.loop, cfg.capture), self._clock_ns,
            rate_hz=cfg.rate_hz, backoff=Backoff(cfg.reopen_initial_s,
                                                 max(cfg.reopen_max_s, cfg.reopen_initial_s)),
            on_event=self._queue_event, on_frame=self._trigger).start()
        self.get_logger().info(f"reading {self.spec.describe()}, camera_info "
                               f"{cfg.camera_info_url}")

    def _clock_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def _trigger(self) -> None:
        """Capture thread: wake the executor (never after destroy_node began)."""
        with self._wake_lock:
            if not self._closing:
                self._wake.trigger()

    def _queue_event(self, event: GrabberEvent) -> None:
        """Capture thread: hand the event to the executor thread (which owns the health)."""
        self._events.append(event)
        self._trigger()

    def _on_wake(self) -> None:
        while self._events:
            self._handle_event(self._events.popleft())
        update = self.grabber.frames.get()
        if update is None or update.seq <= self._last_seq:
            return
        health = self.diagnostics.health
        health.count("dropped", update.seq - self._last_seq - 1)
        self._last_seq = update.seq
        frame = update.value
        self._check_size(frame.image.shape[1], frame.image.shape[0])
        try:
            image, camera = self.processor.apply(frame.image)
        except FrameFormatError as exc:
            health.count("failed")
            self._last_error = str(exc)
            self.get_logger().warn(f"skipping frame: {exc}", throttle_duration_sec=5.0)
            return
        stamp = Time(nanoseconds=frame.stamp_ns).to_msg()
        self._image_pub.publish(array_to_image(image, self.config.output.encoding, stamp,
                                               self.config.frame_id))
        self._info_pub.publish(self._camera_info(camera, stamp))
        now_ns = self._clock_ns()
        health.count("published")
        health.tick("published", now_ns * 1e-9)
        health.sample("latency_ms", (now_ns - frame.stamp_ns) * 1e-6)

    def _check_size(self, width: int, height: int) -> None:
        if (width, height) not in self._sizes_seen:
            self._sizes_seen.add((width, height))
            if self.processor.scales_camera(width, height):
                self.get_logger().warn(
                    f"frames are {width}x{height}, camera_info is {self.camera.width}x"
                    f"{self.camera.height}: intrinsics scaled to the frame size")

    def _camera_info(self, camera: CameraModel, stamp: Any) -> CameraInfo:
        if self._info_cache is None or self._info_cache[0] != camera:
            self._info_cache = (camera, model_to_camera_info(camera, stamp,
                                                             self.config.frame_id))
        msg = self._info_cache[1]
        msg.header.stamp = stamp
        return msg

    def _handle_event(self, event: GrabberEvent) -> None:
        self.diagnostics.health.count(_EVENT_COUNTERS[event.kind])
        log = self.get_logger()
        if event.kind is EventKind.OPENED:
            log.info(event.message)
            return
        self._last_error = event.message
        if event.retry_in_s is not None:
            log.warn(f"{event.message}; retrying in {event.retry_in_s:.1f} s",
                     throttle_duration_sec=5.0)
        elif event.kind is EventKind.ENDED:
            log.info(f"{event.message}: no more frames (loop is off)")
        else:
            log.warn(event.message, throttle_duration_sec=5.0)

    def _status(self, now_s: float) -> tuple[Level, str, dict[str, str]]:
        state = self.grabber.state
        values = {"source": self.spec.describe(), "state": state.value,
                  "captured": str(self.grabber.captured), "last error": self._last_error}
        if state is GrabberState.STREAMING:
            return Level.OK, "streaming", values
        if state is GrabberState.ENDED:
            return Level.OK, "source ended", values
        return Level.WARN, f"{state.value}: {self._last_error or 'no frames yet'}", values

    def destroy_node(self) -> None:
        with self._wake_lock:
            self._closing = True
        self.grabber.stop(timeout_s=2.0)  # a stream read in progress ends by its timeout
        super().destroy_node()


CONFIG = CameraNodeConfig
NODE = CameraNode


def main(args: list[str] | None = None) -> int:
    return run_node(CameraNode, args)
