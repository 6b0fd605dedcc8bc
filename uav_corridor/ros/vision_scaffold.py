"""What the two vision nodes share: the camera model, the estimator, failures and status.

`VisionNode` is the base of vanishing_point_node and corridor_pose_node. It declares the
node's config (which has `camera: FallbackCamera` and `estimator: EstimatorParams`), keeps
the camera model from /camera/camera_info (`camera.tracker.CameraModelTracker`), builds the
estimator for the model in use, and counts in /diagnostics what went wrong: bad input, bad
CameraInfo, internal errors, and each failure reason under `failure_counter(reason)`.
"""

from __future__ import annotations

from typing import Any

from rclpy.node import Node
from sensor_msgs.msg import CameraInfo

from uav_corridor.camera.tracker import CameraModelTracker
from uav_corridor.common.camera_model import CameraModel
from uav_corridor.ros import qos, topics
from uav_corridor.ros.conversions.errors import MessageConversionError
from uav_corridor.ros.conversions.image import camera_info_to_model
from uav_corridor.ros.diagnostics import DiagnosticsPublisher
from uav_corridor.ros.parameters import declare_config
from uav_corridor.util.health import Level
from uav_corridor.vision import CorridorEstimator, FailureReason

#: counters every vision node reports from the start (0 until something happens)
COMMON_COUNTERS = ("processed", "failed", "bad input", "bad camera_info", "internal errors")


def failure_counter(reason: FailureReason) -> str:
    """The /diagnostics counter of one failure reason, e.g. "reason: too few segments"."""
    return f"reason: {reason.value}"


class VisionNode(Node):
    """Base of the vision nodes; subclasses set ACTIVE/IDLE texts and add their I/O."""

    ACTIVE = "processing"
    IDLE = "no output"

    def __init__(self, node_name: str, config_cls: type, counters: tuple[str, ...] = (),
                 **node_kwargs: Any) -> None:
        super().__init__(node_name, **node_kwargs)
        self.config = declare_config(self, config_cls)
        self.tracker = CameraModelTracker(self.config.camera.model(),
                                          getattr(self.config, "camera_info_wait_s", 0.0))
        self._estimator: CorridorEstimator | None = None
        self.last_failure = ""
        self.diagnostics = DiagnosticsPublisher(self, status=self._status)
        for key in (*COMMON_COUNTERS, *counters):
            self.diagnostics.health.count(key, 0)
        self.create_subscription(CameraInfo, topics.CAMERA_INFO, self._on_camera_info,
                                 qos.SENSOR_DATA)

    def now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def estimator_for(self, camera: CameraModel) -> CorridorEstimator:
        """The estimator for `camera`, rebuilt only when the model changes."""
        if self._estimator is None or self._estimator.camera != camera:
            self._estimator = CorridorEstimator(camera, self.config.estimator)
        return self._estimator

    def warn(self, counter: str, text: str) -> None:
        self.diagnostics.health.count(counter)
        self.get_logger().warn(text, throttle_duration_sec=5.0)

    def internal_error(self, exc: Exception) -> None:
        """A library bug on one frame: counted and logged; the pipeline goes on."""
        self.diagnostics.health.count("internal errors")
        self.last_failure = repr(exc)
        self.get_logger().error(f"estimator failed on a frame: {exc!r}",
                                throttle_duration_sec=5.0)

    def count_failure(self, reason: FailureReason, text: str) -> None:
        health = self.diagnostics.health
        health.count("failed")
        health.count(failure_counter(reason))
        self.last_failure = text

    def count_processed(self, stamp_s: float, compute_ms: float) -> None:
        """One frame done: its rate, the latency from its stamp, the compute time."""
        health, done_s = self.diagnostics.health, self.now_s()
        health.count("processed")
        health.tick("processed", done_s)
        health.sample("latency_ms", (done_s - stamp_s) * 1e3)
        health.sample("compute_ms", compute_ms)

    def _on_camera_info(self, msg: CameraInfo) -> None:
        try:
            model = camera_info_to_model(msg)
        except MessageConversionError as exc:
            self.warn("bad camera_info", f"ignoring CameraInfo: {exc}")
            return
        if self.tracker.update(model):
            self.get_logger().info(f"camera model from CameraInfo: {model.width}x"
                                   f"{model.height}, fx={model.fx:.1f}, fy={model.fy:.1f}")

    def status_values(self) -> dict[str, str]:
        """Extra key/values of this node's /diagnostics status."""
        return {}

    def status_problem(self, now_s: float) -> str | None:
        """A warning that overrides the rate check (None: nothing wrong)."""
        return None

    def _status(self, now_s: float) -> tuple[Level, str, dict[str, str]]:
        values = {"camera model": self.tracker.source, "last failure": self.last_failure,
                  **self.status_values()}
        problem = self.status_problem(now_s)
        if problem is not None:
            return Level.WARN, problem, values
        rate = self.diagnostics.health.rates.get("processed")
        if rate is None or rate.rate_hz(now_s) == 0.0:
            return Level.WARN, self.IDLE, values
        return Level.OK, self.ACTIVE, values
