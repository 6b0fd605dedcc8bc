"""velocity_observer: mocap poses (+ command, + vision offsets) -> /state/odometry.

Subscribes to `/mocap/<object_name>/pose` (MOCAP QoS), `/cmd/attitude_thrust` (the known
input, when `command.enabled`) and `/vision/corridor_offset` (when `vision.enabled`);
publishes nav_msgs/Odometry (frame `world`, child `base_link`, twist in base_link) for every
incorporated pose, stamped with that pose's stamp; while poses are missing for longer than
`predict_after_s`, predictions at `predict_rate_hz` (stamped with the last pose's stamp plus
the time since it arrived) for up to `max_gap_s`, so the controller rides through a short
mocap drop-out and fails safe on a long one; and optionally the finite-difference
velocity on /state/velocity_fd (TwistStamped, world). The estimator is
`uav_corridor.estimation.estimator.VelocityEstimator` (docs/estimation.md).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

from geometry_msgs.msg import PoseStamped, TwistStamped, Vector3Stamped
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
from uav_corridor.ros.conversions.vector import vector3_to_offset, velocity_to_twist
from uav_corridor.ros.diagnostics import DiagnosticsPublisher
from uav_corridor.ros.parameters import declare_config
from uav_corridor.ros.runner import run_node
from uav_corridor.util.config import param
from uav_corridor.util.health import Level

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


class VelocityObserver(Node):
    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__("velocity_observer", **node_kwargs)
        self.config = declare_config(self, VelocityObserverConfig)
        self.core = VelocityEstimator(self.config)
        self.fd = FiniteDifference()
        self.diagnostics = DiagnosticsPublisher(self, status=self._status)
        self._last_pose_s: float | None = None  # node clock when the last pose arrived
        self._pose_stamp_s: float | None = None  # its estimate's stamp
        self._odom_pub = self.create_publisher(Odometry, topics.ODOMETRY, qos.STATE)
        self._fd_pub = (self.create_publisher(TwistStamped, topics.VELOCITY_FD, qos.STATE)
                        if self.config.publish_velocity_fd else None)
        pose_topic = topics.mocap_pose(ros_name(self.config.object_name))
        self.create_subscription(PoseStamped, pose_topic, self._on_pose, qos.MOCAP)
        if self.config.command.enabled:
            self.create_subscription(Joy, topics.COMMAND, self._on_command, qos.COMMAND)
        if self.config.vision.enabled:
            self.create_subscription(Vector3Stamped, topics.CORRIDOR_OFFSET, self._on_offset,
                                     qos.STATE)
        if self.config.predict_after_s > 0:
            self.create_timer(1.0 / self.config.predict_rate_hz, self._predict)
        self.get_logger().info(f"estimating from {pose_topic} with {self._describe()}")

    def _describe(self) -> str:
        c = self.config
        text = (f"kalman ({c.kalman.model})" if c.method == "kalman"
                else f"observer (poles {list(c.observer.poles_rad_s)} rad/s)")
        return text + (", command input" if c.command.enabled else "") + (
            ", vision offsets" if c.vision.enabled else "")

    def _now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_pose(self, msg: PoseStamped) -> None:
        start = time.perf_counter()
        self._last_pose_s = self._now_s()
        self.diagnostics.health.tick("pose", self._last_pose_s)
        try:
            measurement = pose_to_measurement(msg)
            step = self.core.add_pose(measurement)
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
        """In a drop-out of the poses: the estimate predicted to now, on the poses' clock."""
        if self._last_pose_s is None or self._pose_stamp_s is None:
            return
        silent_s = self._now_s() - self._last_pose_s
        if silent_s <= self.config.predict_after_s:
            return
        estimate = self.core.predicted(self._pose_stamp_s + silent_s)
        if estimate is None:
            return  # beyond max_gap_s: no odometry (the controller fails safe)
        self.diagnostics.health.count("predicted")
        self._odom_pub.publish(estimate_to_odometry(estimate, self.config.frame_id,
                                                    self.config.child_frame_id))

    def _on_command(self, msg: Joy) -> None:
        try:
            self.core.add_command(joy_to_command(msg), self._now_s())
            self.diagnostics.health.count("command")
        except (MessageConversionError, EstimationError) as exc:
            self._reject("invalid_command", f"dropping a command: {exc}")

    def _on_offset(self, msg: Vector3Stamped) -> None:
        try:
            step = self.core.add_corridor_offset(vector3_to_offset(msg))
        except (MessageConversionError, EstimationError) as exc:
            self._reject("invalid_offset", f"dropping corridor offsets: {exc}")
            return
        self._publish(step)

    def _publish(self, step: Step) -> None:
        self.diagnostics.health.count(step.event.value)
        if step.event in _RESTARTS:
            self.get_logger().warn(f"estimate re-initialised after {_RESTARTS[step.event]}",
                                   throttle_duration_sec=5.0)
        if step.estimate is not None:
            self._odom_pub.publish(estimate_to_odometry(step.estimate, self.config.frame_id,
                                                        self.config.child_frame_id))

    def _reject(self, key: str, text: str) -> None:
        self.diagnostics.health.count(key)
        self.get_logger().warn(text, throttle_duration_sec=5.0)

    def _status(self, now_s: float) -> tuple[Level, str, dict[str, str]]:
        extra = {"method": self._describe(),
                 "command input active": str(self.core.input_active)}
        if self._last_pose_s is None:
            return Level.WARN, "no pose received yet", extra
        if now_s - self._last_pose_s > self.config.stale_timeout_s:
            return Level.STALE, f"no pose for {now_s - self._last_pose_s:.2f} s", extra
        if not self.core.initialised:
            return Level.WARN, "waiting for a valid pose", extra
        return Level.OK, "ok", extra


CONFIG = VelocityObserverConfig
NODE = VelocityObserver


def main(args: list[str] | None = None) -> int:
    return run_node(VelocityObserver, args)
