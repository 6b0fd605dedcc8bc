"""velocity_observer: mocap poses (+ command, + vision) -> /state/odometry.

Inputs: `/mocap/<object_name>/pose`, `/cmd/attitude_thrust` (the known input, when
`command.enabled`) and, when `vision.enabled`, `/vision/corridor_offset` (`vision.input:
offsets`) or `/vision/odometry` (`odometry`: the camera's corridor pose). Publishes
nav_msgs/Odometry (world -> base_link) per incorporated pose; in a drop-out of the poses,
predictions at `predict_rate_hz` up to `max_gap_s`; on the vision alone, the estimate
predicted to now (the controller never sees the image latency), until `max_gap_s` without
vision; optionally /state/velocity_fd. Core: `estimation.estimator` (docs/estimation.md).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

from geometry_msgs.msg import PoseStamped, QuaternionStamped, TwistStamped, Vector3Stamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from sensor_msgs.msg import Joy

from uav_corridor.estimation.estimator import EstimatorConfig, VelocityEstimator
from uav_corridor.estimation.finite_difference import FiniteDifference
from uav_corridor.estimation.types import EstimationError, Event, Step
from uav_corridor.mocap.stream import ros_name
from uav_corridor.ros import qos, topics
from uav_corridor.ros.conversions.command import joy_to_command
from uav_corridor.ros.conversions.errors import MessageConversionError
from uav_corridor.ros.conversions.odometry import estimate_to_odometry
from uav_corridor.ros.conversions.pose import pose_to_measurement
from uav_corridor.ros.conversions.stamps import stamp_to_s
from uav_corridor.ros.conversions.vector import vector3_to_offset, velocity_to_twist
from uav_corridor.ros.conversions.vision_odometry import msg_to_vision_odometry
from uav_corridor.ros.diagnostics import DiagnosticsPublisher
from uav_corridor.ros.observer_status import describe, status
from uav_corridor.ros.parameters import declare_config
from uav_corridor.ros.runner import run_node
from uav_corridor.util.config import param

#: events after which the estimate started over (logged as warnings)
_RESTARTS = {Event.REINITIALISED_GAP: "a gap longer than max_gap_s",
             Event.RESET_TIME_BACKWARDS: "time going backwards",
             Event.REINITIALISED_JUMP: "max_rejections poses in a row beyond the gate"}


@dataclass(frozen=True)
class VelocityObserverConfig(EstimatorConfig):
    object_name: str = param("uav", "tracked object: subscribes to /mocap/<object_name>/pose")
    frame_id: str = param("world", "frame of the published pose (and of the mocap poses)")
    child_frame_id: str = param("base_link", "body frame; the twist is expressed in it")
    publish_velocity_fd: bool = param(False, "also publish the finite-difference velocity on "
                                             "/state/velocity_fd (comparison)")
    stale_timeout_s: float = param(0.1, "no pose for this long: /diagnostics reports stale",
                                   min=0.001, max=60.0, unit="s")
    predict_after_s: float = param(0.03, "no pose for this long: publish predictions (until "
                                   "max_gap_s after the last one); 0 = never", min=0.0,
                                   max=10.0, unit="s")
    predict_rate_hz: float = param(100.0, "rate of the predictions in a drop-out", min=1.0,
                                   max=1000.0, unit="Hz")
    vision_lead_s: float = param(0.0, "on the vision alone, predict at most this far past the "
                                 "newest camera frame (/vision/rotation, every frame with a "
                                 "Manhattan frame): a lagging camera holds the commands' "
                                 "stamps back, and a lockstep sim with them; 0 = to now",
                                 min=0.0, max=5.0, unit="s")


class VelocityObserver(Node):
    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__("velocity_observer", **node_kwargs)
        self.config = declare_config(self, VelocityObserverConfig)
        self.core = VelocityEstimator(self.config)
        self.fd = FiniteDifference()
        self.diagnostics = DiagnosticsPublisher(
            self, status=lambda now: status(self.config, self.core, self._last_pose_s, now))
        self._last_pose_s: float | None = None  # node clock when the last pose arrived
        self._pose_stamp_s: float | None = None  # its estimate's stamp
        self._odom_pub = self.create_publisher(Odometry, topics.ODOMETRY, qos.STATE)
        self._fd_pub = (self.create_publisher(TwistStamped, topics.VELOCITY_FD, qos.STATE)
                        if self.config.publish_velocity_fd else None)
        pose_topic = topics.mocap_pose(ros_name(self.config.object_name))
        self.create_subscription(PoseStamped, pose_topic, self._on_pose, qos.MOCAP)
        if self.config.command.enabled:
            self.create_subscription(Joy, topics.COMMAND, self._on_command, qos.COMMAND)
        self._vision_odometry = self.config.vision.enabled and \
            self.config.vision.input == "odometry"
        self._frame_s = -1e18  # stamp of the newest camera frame the vision processed
        if self._vision_odometry:
            self.create_subscription(Odometry, topics.VISION_ODOMETRY, self._on_vision,
                                     qos.STATE)
            self.create_subscription(QuaternionStamped, topics.ROTATION, self._on_frame,
                                     qos.STATE)
        elif self.config.vision.enabled:
            self.create_subscription(Vector3Stamped, topics.CORRIDOR_OFFSET, self._on_offset,
                                     qos.STATE)
        if self.config.predict_after_s > 0 or self._vision_odometry:
            self.create_timer(1.0 / self.config.predict_rate_hz, self._predict)
        self.get_logger().info(f"estimating from {pose_topic} with {describe(self.config)}")

    def _now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_pose(self, msg: PoseStamped) -> None:
        start = time.perf_counter()
        self._last_pose_s = self._now_s()
        self.diagnostics.health.tick("pose", self._last_pose_s)
        try:
            measurement = pose_to_measurement(msg)
            step = self.core.add_pose(measurement, self._last_pose_s)
        except (MessageConversionError, EstimationError) as exc:
            self._reject("invalid_pose", f"dropping a pose: {exc}")
            return
        if step.estimate is not None:
            self._pose_stamp_s = step.estimate.stamp_s
        self._publish(step)
        if self._fd_pub is not None:
            velocity = self.fd.add(measurement.stamp_s, measurement.position_m)
            if velocity is not None:
                self._fd_pub.publish(velocity_to_twist(velocity, measurement.stamp_s,
                                                       self.config.frame_id))
        self.diagnostics.health.sample("process_ms", (time.perf_counter() - start) * 1e3)

    def _predict(self) -> None:
        """While the vision alone holds the estimate: predicted to now. In a drop-out of
        the poses: predicted to now on the poses' clock (their latency kept)."""
        if self.core.mode(self._now_s()) == "vision":
            self._publish_predicted(self._vision_now_s())
        elif self._last_pose_s is not None and self._pose_stamp_s is not None and \
                self.config.predict_after_s > 0:
            silent_s = self._now_s() - self._last_pose_s
            if silent_s > self.config.predict_after_s:
                self._publish_predicted(self._pose_stamp_s + silent_s)

    def _on_command(self, msg: Joy) -> None:
        try:
            self.core.add_command(joy_to_command(msg), self._now_s())
            self.diagnostics.health.count("command")
        except (MessageConversionError, EstimationError) as exc:
            self._reject("invalid_command", f"dropping a command: {exc}")

    def _publish_predicted(self, stamp_s: float) -> bool:
        estimate = self.core.predicted(stamp_s)
        if estimate is None:
            return False  # beyond max_gap_s: no odometry (the controller fails safe)
        self.diagnostics.health.count("predicted")
        self._odom_pub.publish(estimate_to_odometry(estimate, self.config.frame_id,
                                                    self.config.child_frame_id))
        return True

    def _on_frame(self, msg: QuaternionStamped | Odometry) -> None:
        self._frame_s = max(self._frame_s, stamp_to_s(msg.header.stamp))

    def _vision_now_s(self) -> float:
        lead = self.config.vision_lead_s
        now = self._now_s()
        return now if lead <= 0 else min(now, self._frame_s - self.config.vision.stamp_delay_s
                                         + lead)

    def _on_vision(self, msg: Odometry) -> None:
        self._on_frame(msg)  # a frame the vision processed, too
        try:
            step = self.core.add_vision_odometry(msg_to_vision_odometry(msg), self._now_s())
        except (MessageConversionError, EstimationError) as exc:
            self._reject("invalid_vision", f"dropping vision odometry: {exc}")
            return
        self.diagnostics.health.tick("vision", self._now_s())
        if step.estimate is not None and self._publish_predicted(self._vision_now_s()):
            step = Step(step.event, None, step.also)  # published as predicted to now
        self._publish(step)

    def _on_offset(self, msg: Vector3Stamped) -> None:
        try:
            step = self.core.add_corridor_offset(vector3_to_offset(msg))
        except (MessageConversionError, EstimationError) as exc:
            self._reject("invalid_offset", f"dropping corridor offsets: {exc}")
            return
        self._publish(step)

    def _publish(self, step: Step) -> None:
        self.diagnostics.health.count(step.event.value)
        for event in step.also:
            self.diagnostics.health.count(event.value)
        if step.event in _RESTARTS:
            self.get_logger().warn(f"estimate re-initialised after {_RESTARTS[step.event]}",
                                   throttle_duration_sec=5.0)
        if step.estimate is not None:
            self._odom_pub.publish(estimate_to_odometry(step.estimate, self.config.frame_id,
                                                        self.config.child_frame_id))

    def _reject(self, key: str, text: str) -> None:
        self.diagnostics.health.count(key)
        self.get_logger().warn(text, throttle_duration_sec=5.0)

CONFIG = VelocityObserverConfig
NODE = VelocityObserver


def main(args: list[str] | None = None) -> int:
    return run_node(VelocityObserver, args)
