"""vanishing_point_node: Image -> classified segments, finite vanishing point, rotation.

Wraps stage 1 of `vision.CorridorEstimator` (EDLines segments, vertical / horizontal /
diagonal split, RANSAC Manhattan frame). The image subscription is best effort with depth 1,
so only the newest frame is processed and latency never builds up; frames the middleware
dropped meanwhile are counted from the publication sequence numbers. Every output carries the
image's header. Intrinsics come from /camera/camera_info, or from the `camera.*` parameters
when no CameraInfo arrives within `camera_info_wait_s` of the first image.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from geometry_msgs.msg import PointStamped, QuaternionStamped
from rclpy.node import Node
from sensor_msgs.msg import CameraInfo, Image
from visualization_msgs.msg import MarkerArray

from uav_corridor.camera.tracker import CameraModelTracker, FallbackCamera
from uav_corridor.ros import qos, topics
from uav_corridor.ros.conversions import (
    MessageConversionError,
    array_to_image,
    camera_info_to_model,
    image_to_vision_array,
    rotation_to_msg,
    segments_to_markers,
    stamp_to_s,
    vanishing_point_to_msg,
)
from uav_corridor.ros.diagnostics import DiagnosticsPublisher
from uav_corridor.ros.parameters import declare_config
from uav_corridor.ros.runner import run_node
from uav_corridor.util.config import param
from uav_corridor.util.health import Level
from uav_corridor.util.pairing import GapCounter
from uav_corridor.vision import CameraModel, CorridorEstimator, EstimatorParams, VisionError
from uav_corridor.vision.overlay import draw

COUNTERS = ("received", "processed", "failed", "dropped", "bad input", "bad camera_info",
            "waiting for camera_info", "internal errors")


def reason_key(reason: str) -> str:
    """A failure reason without its figures ("too few segments (3 < 8)" -> "too few
    segments"), so that /diagnostics counts a bounded set of reasons."""
    return "reason: " + reason.split(" (")[0].split(":")[0].strip()


@dataclass(frozen=True)
class VanishingPointNodeConfig:
    debug_image_rate_hz: float = param(5.0, "rate of the overlay on /vision/debug_image "
                                            "(0: off)", min=0.0, max=1000.0, unit="Hz")
    camera_info_wait_s: float = param(1.0, "how long after the first image to wait for a "
                                           "CameraInfo before using the camera.* parameters",
                                      min=0.0, max=600.0, unit="s")
    camera: FallbackCamera = field(default_factory=FallbackCamera)
    estimator: EstimatorParams = field(default_factory=EstimatorParams)


class VanishingPointNode(Node):
    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__("vanishing_point_node", **node_kwargs)
        self.config = cfg = declare_config(self, VanishingPointNodeConfig)
        self.tracker = CameraModelTracker(cfg.camera.model(), cfg.camera_info_wait_s)
        self._estimator: CorridorEstimator | None = None
        self._gaps = GapCounter()
        self._last_debug_s = -float("inf")
        self._last_reason = ""
        self.diagnostics = DiagnosticsPublisher(self, status=self._status)
        for key in COUNTERS:
            self.diagnostics.health.count(key, 0)
        self._segments_pub = self.create_publisher(MarkerArray, topics.SEGMENTS, qos.STATE)
        self._vp_pub = self.create_publisher(PointStamped, topics.VANISHING_POINT, qos.STATE)
        self._rotation_pub = self.create_publisher(QuaternionStamped, topics.ROTATION,
                                                   qos.STATE)
        self._debug_pub = self.create_publisher(Image, topics.DEBUG_IMAGE, qos.SENSOR_DATA)
        self.create_subscription(Image, topics.CAMERA_IMAGE, self._on_image, qos.LATEST_ONLY)
        self.create_subscription(CameraInfo, topics.CAMERA_INFO, self._on_camera_info,
                                 qos.SENSOR_DATA)

    def _now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _warn(self, counter: str, text: str) -> None:
        self.diagnostics.health.count(counter)
        self.get_logger().warn(text, throttle_duration_sec=5.0)

    def _error(self, text: str) -> None:
        self.diagnostics.health.count("internal errors")
        self._last_reason = text
        self.get_logger().error(text, throttle_duration_sec=5.0)

    def _on_camera_info(self, msg: CameraInfo) -> None:
        try:
            model = camera_info_to_model(msg)
        except MessageConversionError as exc:
            self._warn("bad camera_info", f"ignoring CameraInfo: {exc}")
            return
        if self.tracker.update(model):
            self.get_logger().info(f"camera model from CameraInfo: {model.width}x"
                                   f"{model.height}, fx={model.fx:.1f}, fy={model.fy:.1f}")

    def _estimator_for(self, camera: CameraModel) -> CorridorEstimator:
        if self._estimator is None or self._estimator.camera != camera:
            self._estimator = CorridorEstimator(camera, self.config.estimator)
        return self._estimator

    def _on_image(self, msg: Image, info: dict[str, Any]) -> None:
        health = self.diagnostics.health
        health.count("dropped", self._gaps.update(info.get("publication_sequence_number")))
        health.count("received")
        now_s = self._now_s()
        try:
            image = image_to_vision_array(msg)
        except MessageConversionError as exc:
            self._warn("bad input", f"skipping image: {exc}")
            return
        camera = self.tracker.model_for(image.shape[1], image.shape[0], now_s)
        if camera is None:
            health.count("waiting for camera_info")
            return
        try:
            result = self._estimator_for(camera).estimate_rotation(image)
        except VisionError as exc:
            self._warn("bad input", f"skipping image: {exc}")
            return
        except Exception as exc:  # a library bug must not stop the camera pipeline
            self._error(f"estimator failed on a frame: {exc!r}")
            return
        header = msg.header
        if result.ok:
            self._vp_pub.publish(vanishing_point_to_msg(result.vanishing_point, header))
        if result.rotation is not None:
            self._rotation_pub.publish(rotation_to_msg(result.rotation, header))
        self._segments_pub.publish(segments_to_markers(result.segments, result.labels, camera,
                                                       header))
        self._maybe_publish_debug(image, result, camera, msg, now_s)
        done_s = self._now_s()
        health.count("processed")
        health.tick("processed", done_s)
        health.sample("latency_ms", (done_s - stamp_to_s(header.stamp)) * 1e3)
        health.sample("compute_ms", result.timings_ms.get("total", float("nan")))
        if not result.ok:
            health.count("failed")
            health.count(reason_key(result.reason))
            self._last_reason = result.reason

    def _maybe_publish_debug(self, image: Any, result: Any, camera: CameraModel, msg: Image,
                             now_s: float) -> None:
        rate = self.config.debug_image_rate_hz
        if rate <= 0 or now_s - self._last_debug_s < 1.0 / rate:
            return
        self._last_debug_s = now_s
        overlay = draw(image, result, camera, scale=1)
        self._debug_pub.publish(array_to_image(overlay, "bgr8", msg.header.stamp,
                                               msg.header.frame_id))

    def _status(self, now_s: float) -> tuple[Level, str, dict[str, str]]:
        values = {"camera model": self.tracker.source, "last failure": self._last_reason}
        rate = self.diagnostics.health.rates.get("processed")
        if rate is None or rate.rate_hz(now_s) == 0.0:
            return Level.WARN, "no images", values
        return Level.OK, "processing", values


CONFIG = VanishingPointNodeConfig
NODE = VanishingPointNode


def main(args: list[str] | None = None) -> int:
    return run_node(VanishingPointNode, args)
