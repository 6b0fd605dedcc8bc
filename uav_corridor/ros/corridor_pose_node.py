"""corridor_pose_node: segments + vanishing point + rotation -> corridor pose and offsets.

Wraps stage 2 of `vision.CorridorEstimator` (principal corridor-edge lines per quadrant,
lateral / vertical offsets) on what stage 1 found: /vision/segments (a PointCloud2 record
array with each segment's class and supported axis, so nothing of stage 1 is redone),
/vision/vanishing_point and /vision/rotation. The three inputs of one frame are paired by
identical header stamp (`util.pairing.StampPairer`, newest first). Publishes, with the
frame's stamp: the camera pose in the corridor frame (metric y, z when
`estimator.corridor_width_m` and `estimator.corridor_height_m` are set, else y_r, z_r;
x = 0, not observable; orientation R_k_from_c), the offsets (Vector3Stamped y = y_r,
z = z_r) and, for display, the principal lines. A frame without an estimate publishes
nothing and its reason is counted.

The temporal gate (`vision.tracking.OffsetTracker`, `tracking.*`, on by default): the
tracked offsets and their velocity gate each frame's cross-section hypotheses, so a door or
a light strip passing the camera does not make the offsets jump; the track resets cleanly
when it is lost (a jump in the stamps backwards, too many frames outside the gate, frames that
keep contradicting it), and that frame is estimated again without the gate to start anew.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from geometry_msgs.msg import (
    PointStamped,
    PoseStamped,
    QuaternionStamped,
    Vector3Stamped,
)
from sensor_msgs.msg import PointCloud2
from visualization_msgs.msg import MarkerArray

from uav_corridor.camera.tracker import FallbackCamera
from uav_corridor.ros import qos, topics
from uav_corridor.ros.conversions.errors import MessageConversionError
from uav_corridor.ros.conversions.markers import principal_lines_to_markers
from uav_corridor.ros.conversions.pose import corridor_pose_to_pose
from uav_corridor.ros.conversions.stamps import stamp_to_s
from uav_corridor.ros.conversions.vector import offset_to_vector3
from uav_corridor.ros.conversions.vision import (
    cloud_to_segments,
    point_to_vanishing_point,
    quaternion_to_rotation,
)
from uav_corridor.ros.runner import run_node
from uav_corridor.ros.vision_scaffold import VisionNode
from uav_corridor.util.config import param
from uav_corridor.util.pairing import StampPairer
from uav_corridor.vision import CorridorResult, EstimatorParams, VisionError
from uav_corridor.vision.tracking import OffsetTracker, TrackingParams, TrackStatus

INPUTS = ("segments", "vanishing_point", "rotation")
COUNTERS = ("paired", "track started", "track lost")


@dataclass(frozen=True)
class CorridorPoseNodeConfig:
    frame_id: str = param("corridor", "frame_id of the pose and offset messages")
    max_pending: int = param(10, "frames waiting for their other inputs before the oldest "
                                 "is given up", min=1, max=1000)
    camera: FallbackCamera = field(default_factory=FallbackCamera)
    estimator: EstimatorParams = field(default_factory=EstimatorParams)
    tracking: TrackingParams = field(default_factory=TrackingParams)


class CorridorPoseNode(VisionNode):
    ACTIVE, IDLE = "estimating", "no pose"

    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__("corridor_pose_node", CorridorPoseNodeConfig, COUNTERS,
                         **node_kwargs)
        est = self.config.estimator
        self.metric = est.corridor_width_m > 0 and est.corridor_height_m > 0
        if (est.corridor_width_m > 0) != (est.corridor_height_m > 0):
            self.get_logger().warn("set both estimator.corridor_width_m and corridor_height_m "
                                   "for a metric pose; publishing normalised offsets")
        self.pairer: StampPairer[Any] = StampPairer(INPUTS, self.config.max_pending)
        self.track = OffsetTracker(self.config.tracking)
        self._track_status = TrackStatus.LOST
        self._pose_pub = self.create_publisher(PoseStamped, topics.CORRIDOR_POSE, qos.STATE)
        self._offset_pub = self.create_publisher(Vector3Stamped, topics.CORRIDOR_OFFSET,
                                                 qos.STATE)
        self._lines_pub = self.create_publisher(MarkerArray, topics.PRINCIPAL_LINES, qos.STATE)
        for key, msg_type, topic in zip(INPUTS, (PointCloud2, PointStamped, QuaternionStamped),
                                        (topics.SEGMENTS, topics.VANISHING_POINT,
                                         topics.ROTATION), strict=True):
            self.create_subscription(msg_type, topic, self._input_callback(key), qos.STATE)

    def _input_callback(self, key: str) -> Any:
        def callback(msg: Any) -> None:
            stamp = msg.header.stamp
            inputs = self.pairer.add(key, stamp.sec * 1_000_000_000 + stamp.nanosec, msg)
            if inputs is not None:
                self._process(inputs)
        return callback

    def _process(self, inputs: dict[str, Any]) -> None:
        self.diagnostics.health.count("paired")
        camera = self.tracker.current()
        header = inputs["segments"].header
        stamp_s = stamp_to_s(header.stamp)
        if self.track.tracking and stamp_s < self.track.last_stamp_s:
            self.track.reset()                       # the clock jumped back (bag loop)
        prior = self.track.prior(stamp_s)
        try:
            args = (cloud_to_segments(inputs["segments"]),
                    point_to_vanishing_point(inputs["vanishing_point"]),
                    quaternion_to_rotation(inputs["rotation"]))
            estimator = self.estimator_for(camera)
            result = estimator.estimate_pose(*args, prior=prior)
            status = self.track.update(result, stamp_s, prior).status
            if status is TrackStatus.RESET:        # the frames disagreed: start again here
                self.diagnostics.health.count("track lost")
                result = estimator.estimate_pose(*args)
                status = self.track.update(result, stamp_s).status
        except (MessageConversionError, VisionError) as exc:
            self.warn("bad input", f"skipping frame: {exc}")
            return
        except Exception as exc:  # a library bug must not stop the pose output for good
            self.internal_error(exc)
            return
        self._track_status = status
        if status is TrackStatus.STARTED:
            self.diagnostics.health.count("track started")
        if not result.ok:
            if result.reason is not None:
                self.count_failure(result.reason, result.failure)
            return
        self._publish(result, header)
        self._lines_pub.publish(principal_lines_to_markers(result.principal_lines, camera,
                                                           header))
        self.count_processed(stamp_s, result.timings_ms.get("total", float("nan")))

    def _publish(self, result: CorridorResult, header: Any) -> None:
        if self.metric:
            position = (0.0, result.y_m, result.z_m)
        else:
            position = (0.0, result.lateral, result.vertical)
        frame_id = self.config.frame_id
        self._pose_pub.publish(corridor_pose_to_pose(position, result.rotation, header.stamp,
                                                     frame_id))
        self._offset_pub.publish(offset_to_vector3(result.lateral, result.vertical,
                                                   header.stamp, frame_id))

    def status_values(self) -> dict[str, str]:
        values = {f"pairing {k}": str(n) for k, n in sorted(self.pairer.counts.items())}
        return values | {"position": "metric" if self.metric else "normalised",
                         "track": self._track_status.value}


CONFIG = CorridorPoseNodeConfig
NODE = CorridorPoseNode


def main(args: list[str] | None = None) -> int:
    return run_node(CorridorPoseNode, args)
