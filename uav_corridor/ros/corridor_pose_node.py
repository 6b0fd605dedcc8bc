"""corridor_pose_node: segments + vanishing point + rotation -> corridor pose and offsets.

Wraps stage 2 of `vision.CorridorEstimator` (principal corridor-edge lines per quadrant,
lateral / vertical offsets). The three inputs of one frame are paired by identical header
stamp (`util.pairing.StampPairer`, newest first). Publishes, with the frame's stamp: the
camera pose in the corridor frame (metric y, z when `estimator.corridor_width_m` and
`estimator.corridor_height_m` are set, else y_r, z_r; x = 0, not observable; orientation
R_k_from_c), the offsets (Vector3Stamped y = y_r, z = z_r) and the principal lines. A frame
without an estimate publishes nothing and its reason is counted.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from geometry_msgs.msg import PointStamped, PoseStamped, QuaternionStamped, Vector3Stamped
from rclpy.node import Node
from sensor_msgs.msg import CameraInfo
from visualization_msgs.msg import MarkerArray

from uav_corridor.camera.tracker import CameraModelTracker, FallbackCamera
from uav_corridor.ros import qos, topics
from uav_corridor.ros.conversions import (
    MessageConversionError,
    camera_info_to_model,
    corridor_offset_to_msg,
    corridor_pose_to_msg,
    markers_to_segments,
    msg_to_rotation,
    msg_to_vanishing_point,
    principal_lines_to_markers,
    stamp_to_s,
)
from uav_corridor.ros.diagnostics import DiagnosticsPublisher
from uav_corridor.ros.parameters import declare_config
from uav_corridor.ros.runner import run_node
from uav_corridor.ros.vanishing_point_node import reason_key
from uav_corridor.util.config import param
from uav_corridor.util.health import Level
from uav_corridor.util.pairing import StampPairer
from uav_corridor.vision import CameraModel, CorridorEstimator, EstimatorParams, VisionError

INPUTS = ("segments", "vanishing_point", "rotation")
COUNTERS = ("paired", "processed", "failed", "bad input", "bad camera_info", "internal errors")


@dataclass(frozen=True)
class CorridorPoseNodeConfig:
    frame_id: str = param("corridor", "frame_id of the pose and offset messages")
    max_pending: int = param(10, "frames waiting for their other inputs before the oldest "
                                 "is given up", min=1, max=1000)
    camera: FallbackCamera = field(default_factory=FallbackCamera)
    estimator: EstimatorParams = field(default_factory=EstimatorParams)


class CorridorPoseNode(Node):
    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__("corridor_pose_node", **node_kwargs)
        self.config = cfg = declare_config(self, CorridorPoseNodeConfig)
        est = cfg.estimator
        self.metric = est.corridor_width_m > 0 and est.corridor_height_m > 0
        if (est.corridor_width_m > 0) != (est.corridor_height_m > 0):
            self.get_logger().warn("set both estimator.corridor_width_m and corridor_height_m "
                                   "for a metric pose; publishing normalised offsets")
        self.tracker = CameraModelTracker(cfg.camera.model())
        self.pairer: StampPairer[Any] = StampPairer(INPUTS, cfg.max_pending)
        self._estimator: CorridorEstimator | None = None
        self._last_reason = ""
        self.diagnostics = DiagnosticsPublisher(self, status=self._status)
        for key in COUNTERS:
            self.diagnostics.health.count(key, 0)
        self._pose_pub = self.create_publisher(PoseStamped, topics.CORRIDOR_POSE, qos.STATE)
        self._offset_pub = self.create_publisher(Vector3Stamped, topics.CORRIDOR_OFFSET,
                                                 qos.STATE)
        self._lines_pub = self.create_publisher(MarkerArray, topics.PRINCIPAL_LINES, qos.STATE)
        for key, msg_type, topic in zip(INPUTS, (MarkerArray, PointStamped, QuaternionStamped),
                                        (topics.SEGMENTS, topics.VANISHING_POINT,
                                         topics.ROTATION), strict=True):
            self.create_subscription(msg_type, topic, self._input_callback(key), qos.STATE)
        self.create_subscription(CameraInfo, topics.CAMERA_INFO, self._on_camera_info,
                                 qos.SENSOR_DATA)

    def _input_callback(self, key: str) -> Any:
        def callback(msg: Any) -> None:
            header = _header(msg)
            if header is None:
                self._warn("bad input", f"{key}: a MarkerArray without markers has no stamp")
                return
            stamp = header.stamp
            inputs = self.pairer.add(key, stamp.sec * 1_000_000_000 + stamp.nanosec, msg)
            if inputs is not None:
                self._process(inputs, stamp)
        return callback

    def _warn(self, counter: str, text: str) -> None:
        self.diagnostics.health.count(counter)
        self.get_logger().warn(text, throttle_duration_sec=5.0)

    def _on_camera_info(self, msg: CameraInfo) -> None:
        try:
            self.tracker.update(camera_info_to_model(msg))
        except MessageConversionError as exc:
            self._warn("bad camera_info", f"ignoring CameraInfo: {exc}")

    def _estimator_for(self, camera: CameraModel) -> CorridorEstimator:
        if self._estimator is None or self._estimator.camera != camera:
            self._estimator = CorridorEstimator(camera, self.config.estimator)
        return self._estimator

    def _process(self, inputs: dict[str, Any], stamp: Any) -> None:
        health = self.diagnostics.health
        health.count("paired")
        camera = self.tracker.current()
        try:
            segments, labels = markers_to_segments(inputs["segments"], camera)
            result = self._estimator_for(camera).estimate_pose(
                segments, labels, msg_to_vanishing_point(inputs["vanishing_point"]),
                msg_to_rotation(inputs["rotation"]))
        except (MessageConversionError, VisionError) as exc:
            self._warn("bad input", f"skipping frame: {exc}")
            return
        except Exception as exc:  # a library bug must not stop the pose output for good
            self.diagnostics.health.count("internal errors")
            self._last_reason = repr(exc)
            self.get_logger().error(f"estimator failed on a frame: {exc!r}",
                                    throttle_duration_sec=5.0)
            return
        if not result.ok:
            health.count("failed")
            health.count(reason_key(result.reason))
            self._last_reason = result.reason
            return
        if self.metric:
            position = (0.0, result.y_m, result.z_m)
        else:
            position = (0.0, result.lateral, result.vertical)
        frame_id = self.config.frame_id
        self._pose_pub.publish(corridor_pose_to_msg(position, result.rotation, stamp, frame_id))
        self._offset_pub.publish(corridor_offset_to_msg(result.lateral, result.vertical, stamp,
                                                        frame_id))
        self._lines_pub.publish(principal_lines_to_markers(
            result.principal_lines, camera, _header(inputs["segments"])))
        now_s = self.get_clock().now().nanoseconds * 1e-9
        health.count("processed")
        health.tick("processed", now_s)
        health.sample("latency_ms", (now_s - stamp_to_s(stamp)) * 1e3)
        health.sample("compute_ms", result.timings_ms.get("total", float("nan")))

    def _status(self, now_s: float) -> tuple[Level, str, dict[str, str]]:
        values = {f"pairing {k}": str(n) for k, n in sorted(self.pairer.counts.items())}
        values |= {"camera model": self.tracker.source, "last failure": self._last_reason,
                   "position": "metric" if self.metric else "normalised"}
        rate = self.diagnostics.health.rates.get("processed")
        if rate is None or rate.rate_hz(now_s) == 0.0:
            return Level.WARN, "no pose", values
        return Level.OK, "estimating", values


def _header(msg: Any) -> Any:
    """The header of a stamped message, or of a MarkerArray's first marker (None if empty)."""
    if isinstance(msg, MarkerArray):
        return msg.markers[0].header if msg.markers else None
    return msg.header


CONFIG = CorridorPoseNodeConfig
NODE = CorridorPoseNode


def main(args: list[str] | None = None) -> int:
    return run_node(CorridorPoseNode, args)
