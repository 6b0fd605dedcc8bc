"""visual_odometry_node: image + vision rotation + offsets -> base_link's pose in the corridor.

Collects /camera/image_raw, /vision/rotation (R_c_from_k) and /vision/corridor_offset per
stamp (`vision.frame_queue`: images wait, grey, for the vision; a frame whose offsets were
not found goes on without them) and runs, frame by frame, the corridor visual odometry
(`vision.odometry`: tracks back-projected onto the corridor's planes, metric from its width
and height). Publishes /vision/odometry (nav_msgs/Odometry, frame `corridor`, child
`base_link`, layout in `ros.conversions.vision_odometry`): the distance travelled along the
corridor, base_link's lateral and vertical position (y_r W/2, z_r H/2 less the mount's
lever arm; without offsets the odometry's own, at `own_offset_noise`) and its attitude in
the corridor (R_c_from_k through the mount `mount.*`), with variances. docs/visual_odometry.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np
from geometry_msgs.msg import QuaternionStamped, Vector3Stamped
from nav_msgs.msg import Odometry
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import Image

from uav_corridor.camera.tracker import FallbackCamera
from uav_corridor.common.corridor import CorridorParams
from uav_corridor.common.measurements import CorridorOdometryMeasurement
from uav_corridor.ros import qos, topics
from uav_corridor.ros.conversions.errors import MessageConversionError
from uav_corridor.ros.conversions.image import image_to_array
from uav_corridor.ros.conversions.stamps import stamp_to_s
from uav_corridor.ros.conversions.vector import vector3_to_offset
from uav_corridor.ros.conversions.vision import quaternion_to_rotation
from uav_corridor.ros.conversions.vision_odometry import vision_odometry_to_msg
from uav_corridor.ros.runner import run_node
from uav_corridor.ros.vision_scaffold import VisionNode
from uav_corridor.util.config import param
from uav_corridor.vision.frame_queue import Frame, FrameQueue
from uav_corridor.vision.mounting import (
    CameraExtrinsics,
    base_link_offsets,
    corridor_from_body,
)
from uav_corridor.vision.odometry import (
    CorridorOdometry,
    FrameGeometry,
    OdometryError,
    OdometryParams,
)

COUNTERS = ("frames", "without offsets", "odometry ok", "chain restarts", "keyframes")


@dataclass(frozen=True)
class VisualOdometryNodeConfig:
    frame_id: str = param("corridor", "frame_id of the odometry (the corridor frame)")
    child_frame_id: str = param("base_link", "child_frame_id of the odometry")
    max_pending: int = param(30, "frames (images) waiting for the vision's rotation and "
                             "offsets before the oldest is given up", min=1, max=1000)
    offset_wait_s: float = param(0.3, "a frame without offsets goes on without them once the "
                                 "newest rotation is this much newer (or a newer frame's "
                                 "offsets came)", min=0.0, max=5.0, unit="s")
    own_offset_noise: float = param(0.03, "1-sigma noise of the odometry's own y and z (frames "
                                    "without the vision's offsets), fraction of W/2 and H/2",
                                    min=1e-4, max=1.0)
    offset_noise: float = param(0.015, "1-sigma noise of the vision's y_r and z_r (the pose's "
                                "y and z variances are this times W/2 and H/2, squared)",
                                min=1e-4, max=1.0)
    attitude_noise_rad: float = param(0.006, "1-sigma noise of the vision's attitude per axis",
                                      min=1e-5, max=1.0, unit="rad")
    restart_variance_m2: float = param(1e4, "added to the travelled distance's variance when "
                                       "the odometry restarts (its displacement is unknown)",
                                       min=1.0, max=1e12, unit="m^2")
    camera: FallbackCamera = field(default_factory=FallbackCamera)
    mount: CameraExtrinsics = field(default_factory=CameraExtrinsics)
    corridor: CorridorParams = field(default_factory=CorridorParams)
    odometry: OdometryParams = field(default_factory=OdometryParams)


class VisualOdometryNode(VisionNode):
    ACTIVE, IDLE = "tracking", "no frames"

    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__("visual_odometry_node", VisualOdometryNodeConfig, COUNTERS,
                         **node_kwargs)
        c = self.config
        self.geometry = c.corridor.geometry()
        self.core: CorridorOdometry | None = None
        self.queue = FrameQueue(round(c.offset_wait_s * 1e9), c.max_pending)
        self._restarts_var_m2 = 0.0
        self._travelled_m = 0.0
        self._pub = self.create_publisher(Odometry, topics.VISION_ODOMETRY, qos.STATE)
        self.create_subscription(Image, topics.CAMERA_IMAGE, self._on_image, qos.SENSOR_DATA)
        self.create_subscription(QuaternionStamped, topics.ROTATION, self._input("rotation"),
                                 qos.STATE)
        self.create_subscription(Vector3Stamped, topics.CORRIDOR_OFFSET,
                                 self._input("offset"), qos.STATE)

    def _add(self, key: str, stamp: Any, value: Any) -> None:
        for frame in self.queue.add(key, stamp.sec * 1_000_000_000 + stamp.nanosec, value):
            self._process(frame)

    def _on_image(self, msg: Image) -> None:
        try:
            image = image_to_array(msg, as_bgr=True)
        except MessageConversionError as exc:
            self.warn("bad input", f"skipping image: {exc}")
            return
        grey = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        self._add("image", msg.header.stamp, np.ascontiguousarray(grey))

    def _input(self, key: str) -> Any:
        def callback(msg: Any) -> None:
            self._add(key, msg.header.stamp, msg)
        return callback

    def _odometry(self, width: int, height: int) -> CorridorOdometry | None:
        camera = self.tracker.model_for(width, height, self.now_s())
        if camera is None:
            return None
        if self.core is None or self.core.camera != camera:
            if self.core is not None:  # a new camera: the tracks cannot carry on
                self._travelled_m = self.core.travelled_m + self._travelled_m
                self._restarts_var_m2 += self.core.drift_var_m2
            g = self.geometry
            self.core = CorridorOdometry(camera, g.width_m, g.height_m, self.config.odometry)
        return self.core

    def _process(self, frame: Frame) -> None:
        health = self.diagnostics.health
        health.count("frames")
        grey = frame.image
        core = self._odometry(grey.shape[1], grey.shape[0])
        if core is None:
            return
        g, c = self.geometry, self.config
        try:
            rotation = quaternion_to_rotation(frame.rotation)
            offset = None if frame.offset is None else vector3_to_offset(frame.offset)
            stamp = frame.rotation.header.stamp
            camera = (offset.y_r * g.half_width_m, offset.z_r * g.half_height_m) \
                if offset is not None else (math.nan, math.nan)
            step = core.process(grey, FrameGeometry(stamp_to_s(stamp), rotation, *camera))
        except (MessageConversionError, OdometryError) as exc:
            self.warn("bad input", f"skipping frame: {exc}")
            return
        except Exception as exc:  # a library bug must not stop the odometry for good
            self.internal_error(exc)
            return
        self._count(step)
        noise = c.offset_noise
        if offset is None:
            health.count("without offsets")
            if not step.ok:
                return  # neither the vision's offsets nor the odometry's own: nothing to say
            camera, noise = (step.camera_y_m, step.camera_z_m), c.own_offset_noise
        r_k_b = corridor_from_body(rotation, c.mount)
        y_m, z_m = base_link_offsets(camera[0], camera[1], r_k_b, c.mount)
        lever_x = float((r_k_b @ np.asarray(c.mount.offset_m, float))[0])
        variance = self._restarts_var_m2 + step.drift_var_m2 + (
            step.std_m ** 2 if step.ok else 0.0)
        measurement = CorridorOdometryMeasurement(
            stamp_to_s(stamp), self._travelled_m + step.travelled_m - lever_x, variance, y_m,
            z_m, (noise * g.half_width_m, noise * g.half_height_m),
            Rotation.from_matrix(r_k_b).as_quat(), c.attitude_noise_rad)
        self._pub.publish(vision_odometry_to_msg(measurement, stamp, c.frame_id,
                                                 c.child_frame_id))
        health.sample("tracks", float(step.tracks))
        health.sample("tracks used", float(step.used))
        self.count_processed(stamp_to_s(stamp), step.timings_ms.get("total", float("nan")))
        self._last_travelled_m = measurement.travelled_m

    def _count(self, step: Any) -> None:
        health = self.diagnostics.health
        if step.ok:
            health.count("odometry ok")
        else:
            self._restarts_var_m2 += self.config.restart_variance_m2
            health.count("chain restarts")
            if step.reason is not None:
                self.count_failure(step.reason, step.reason.value)  # type: ignore[arg-type]
        if step.new_keyframe:
            health.count("keyframes")

    _last_travelled_m = 0.0

    def status_values(self) -> dict[str, str]:
        values = {f"frames {k}": str(n) for k, n in sorted(self.queue.counts.items())}
        return values | {"travelled_m": f"{self._last_travelled_m:.3f}"}


CONFIG = VisualOdometryNodeConfig
NODE = VisualOdometryNode


def main(args: list[str] | None = None) -> int:
    return run_node(VisualOdometryNode, args)
