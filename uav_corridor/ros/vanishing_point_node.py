"""vanishing_point_node: Image -> classified segments, finite vanishing point, rotation.

Wraps stage 1 of `vision.CorridorEstimator` (EDLines segments, vertical / horizontal /
diagonal split, RANSAC Manhattan frame). The image subscription is best effort with depth 1,
so only the newest frame is processed and latency never builds up; frames the middleware
dropped meanwhile are counted from the publication sequence numbers. Every output carries the
image's header: /vision/segments (the data stage 2 takes, a PointCloud2 record array),
/vision/vanishing_point, /vision/rotation, and for display only, when someone subscribes,
/vision/segment_markers and /vision/debug_image. Intrinsics come from /camera/camera_info,
or from the `camera.*` parameters when no CameraInfo arrives within `camera_info_wait_s` of
the first image. A camera whose picture stopped changing (`vision.frozen`) gives no output
and the failure reason "frozen".
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from geometry_msgs.msg import PointStamped, QuaternionStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import Image, PointCloud2
from visualization_msgs.msg import MarkerArray

from uav_corridor.camera.tracker import FallbackCamera
from uav_corridor.common.camera_model import CameraModel
from uav_corridor.ros import qos, topics
from uav_corridor.ros.conversions.errors import MessageConversionError
from uav_corridor.ros.conversions.image import array_to_image, image_to_array
from uav_corridor.ros.conversions.markers import segments_to_markers
from uav_corridor.ros.conversions.stamps import stamp_to_s
from uav_corridor.ros.conversions.vision import (
    rotation_to_quaternion,
    segments_to_cloud,
    vanishing_point_to_point,
)
from uav_corridor.ros.runner import run_node
from uav_corridor.ros.vision_scaffold import VisionNode
from uav_corridor.util.config import param
from uav_corridor.util.pairing import GapCounter
from uav_corridor.vision import EstimatorParams, FailureReason, RotationResult, VisionError
from uav_corridor.vision.frozen import FrozenFrameDetector, FrozenParams
from uav_corridor.vision.overlay import draw

COUNTERS = ("received", "dropped", "waiting for camera_info")


@dataclass(frozen=True)
class VanishingPointNodeConfig:
    debug_image_rate_hz: float = param(5.0, "rate of the overlay on /vision/debug_image "
                                            "(0: off)", min=0.0, max=1000.0, unit="Hz")
    camera_info_wait_s: float = param(1.0, "how long after the first image to wait for a "
                                           "CameraInfo before using the camera.* parameters",
                                      min=0.0, max=600.0, unit="s")
    camera: FallbackCamera = field(default_factory=FallbackCamera)
    frozen: FrozenParams = field(default_factory=FrozenParams)
    estimator: EstimatorParams = field(default_factory=EstimatorParams)


class VanishingPointNode(VisionNode):
    ACTIVE, IDLE = "processing", "no images"

    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__("vanishing_point_node", VanishingPointNodeConfig, COUNTERS,
                         **node_kwargs)
        self.frozen = FrozenFrameDetector(self.config.frozen)
        self._is_frozen = False
        self._speed_m_s: float | None = None
        self._gaps = GapCounter()
        self._last_debug_s = -float("inf")
        self._segments_pub = self.create_publisher(PointCloud2, topics.SEGMENTS, qos.STATE)
        self._markers_pub = self.create_publisher(MarkerArray, topics.SEGMENT_MARKERS,
                                                  qos.STATE)
        self._vp_pub = self.create_publisher(PointStamped, topics.VANISHING_POINT, qos.STATE)
        self._rotation_pub = self.create_publisher(QuaternionStamped, topics.ROTATION,
                                                   qos.STATE)
        self._debug_pub = self.create_publisher(Image, topics.DEBUG_IMAGE, qos.SENSOR_DATA)
        self.create_subscription(Image, topics.CAMERA_IMAGE, self._on_image, qos.LATEST_ONLY)
        self.create_subscription(Odometry, topics.ODOMETRY, self._on_odometry, qos.LATEST_ONLY)

    def _on_odometry(self, msg: Odometry) -> None:
        v = msg.twist.twist.linear  # the body frame: its norm is the speed
        self._speed_m_s = (v.x * v.x + v.y * v.y + v.z * v.z) ** 0.5

    def _on_image(self, msg: Image, info: dict[str, Any]) -> None:
        health = self.diagnostics.health
        health.count("dropped", self._gaps.update(info.get("publication_sequence_number")))
        health.count("received")
        try:
            image = image_to_array(msg, as_bgr=True)
        except MessageConversionError as exc:
            self.warn("bad input", f"skipping image: {exc}")
            return
        camera = self.tracker.model_for(image.shape[1], image.shape[0], self.now_s())
        if camera is None:
            health.count("waiting for camera_info")
            return
        stamp_s = stamp_to_s(msg.header.stamp)
        state = self.frozen.update(image, stamp_s, self._speed_m_s)
        self._is_frozen = state.frozen
        if state.frozen:
            self.count_failure(FailureReason.FROZEN, f"frozen ({state.unchanged_frames} "
                                                     f"frames, {state.unchanged_s:.2f} s)")
            return
        try:
            result = self.estimator_for(camera).estimate_rotation(image)
        except VisionError as exc:
            self.warn("bad input", f"skipping image: {exc}")
            return
        except Exception as exc:  # a library bug must not stop the camera pipeline
            self.internal_error(exc)
            return
        self._publish(result, camera, msg)
        self._maybe_publish_debug(image, result, camera, msg)
        self.count_processed(stamp_s, result.timings_ms.get("total", float("nan")))
        if not result.ok and result.reason is not None:
            self.count_failure(result.reason, result.failure)

    def _publish(self, result: RotationResult, camera: CameraModel, msg: Image) -> None:
        header = msg.header
        if result.ok and result.vanishing_point is not None:
            self._vp_pub.publish(vanishing_point_to_point(result.vanishing_point, header))
        if result.rotation is not None:
            self._rotation_pub.publish(rotation_to_quaternion(result.rotation, header))
        segments = result.segment_set
        self._segments_pub.publish(segments_to_cloud(segments, header))
        if self._markers_pub.get_subscription_count() > 0:
            self._markers_pub.publish(segments_to_markers(segments, camera, header))

    def _maybe_publish_debug(self, image: Any, result: RotationResult, camera: CameraModel,
                             msg: Image) -> None:
        rate, now_s = self.config.debug_image_rate_hz, self.now_s()
        if rate <= 0 or now_s - self._last_debug_s < 1.0 / rate or \
                self._debug_pub.get_subscription_count() == 0:
            return
        self._last_debug_s = now_s
        overlay = draw(image, result, camera, scale=1)
        self._debug_pub.publish(array_to_image(overlay, "bgr8", msg.header.stamp,
                                               msg.header.frame_id))

    def status_problem(self, now_s: float) -> str | None:
        return "camera frozen" if self._is_frozen else None


CONFIG = VanishingPointNodeConfig
NODE = VanishingPointNode


def main(args: list[str] | None = None) -> int:
    return run_node(VanishingPointNode, args)
