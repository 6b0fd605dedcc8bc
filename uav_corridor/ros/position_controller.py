"""position_controller: odometry + reference -> attitude/thrust command at 200 Hz.

Subscribes `/state/odometry` (world -> base_link), `/vision/corridor_offset`,
`/controller/goal`, `/controller/path`; publishes `/cmd/attitude_thrust` (Joy, layout in
conversions.command.COMMAND_AXES, stamp = odometry stamp used) every tick and `/controller/phase`
(latched) on change; serves `/controller/arm`, `/controller/takeoff`, `/controller/land`,
`/controller/follow_corridor`. Tick rate, period jitter and compute time go to /diagnostics.
The law, references and failsafes are in `uav_corridor.control.controller`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

from geometry_msgs.msg import PoseStamped, Vector3Stamped
from nav_msgs.msg import Odometry, Path
from rclpy.node import Node
from sensor_msgs.msg import Joy
from std_msgs.msg import String
from std_srvs.srv import SetBool, Trigger

from uav_corridor.common.corridor import CorridorParams
from uav_corridor.control.controller import (
    ControllerConfig,
    Phase,
    PositionController,
    Reply,
    State,
    StateError,
    VehicleConfig,
)
from uav_corridor.control.reference import ReferenceError
from uav_corridor.ros import qos, topics
from uav_corridor.ros.conversions.command import command_to_joy
from uav_corridor.ros.conversions.errors import MessageConversionError
from uav_corridor.ros.conversions.odometry import odometry_to_estimate
from uav_corridor.ros.conversions.path import path_to_waypoints
from uav_corridor.ros.conversions.pose import pose_to_goal, setpoint_to_pose
from uav_corridor.ros.conversions.vector import vector3_to_offset
from uav_corridor.ros.diagnostics import DiagnosticsPublisher
from uav_corridor.ros.parameters import declare_config
from uav_corridor.ros.runner import run_node
from uav_corridor.util.config import param
from uav_corridor.util.health import Level


@dataclass(frozen=True)
class PositionControllerConfig(ControllerConfig):
    rate_hz: float = param(200.0, "control tick rate", min=1.0, max=1000.0, unit="Hz")
    tick_on_odometry: bool = param(False, "also tick as soon as new odometry arrives "
                                   "(lowest latency; the timer keeps running)")
    platform: str = param("", "platform preset (config/platforms/<name>.yaml) giving mass "
                          "and max thrust; empty = use vehicle.*")
    frame_id: str = param("base_link", "frame_id of the command")
    corridor: CorridorParams = field(default_factory=CorridorParams)


def resolve_vehicle(config: PositionControllerConfig) -> PositionControllerConfig:
    """Mass and max thrust from the platform preset when one is named."""
    if not config.platform:
        return config
    from dataclasses import replace

    from uav_corridor.common.platform import load_platform

    platform = load_platform(config.platform)
    return replace(config, vehicle=VehicleConfig(platform.mass_kg, platform.max_thrust_n))


class PositionControllerNode(Node):
    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__("position_controller", **node_kwargs)
        self.config = resolve_vehicle(declare_config(self, PositionControllerConfig))
        self.core = PositionController(self.config, self.config.corridor.geometry())
        self.diagnostics = DiagnosticsPublisher(self, status=self._status)
        self._cmd_pub = self.create_publisher(Joy, topics.COMMAND, qos.COMMAND)
        self._phase_pub = self.create_publisher(String, topics.CONTROLLER_PHASE, qos.LATCHED)
        self._setpoint_pub = self.create_publisher(PoseStamped, topics.CONTROLLER_SETPOINT,
                                                   qos.STATE)
        self.create_subscription(Odometry, topics.ODOMETRY, self._on_odometry, qos.STATE)
        self.create_subscription(Vector3Stamped, topics.CORRIDOR_OFFSET, self._on_offset,
                                 qos.STATE)
        self.create_subscription(PoseStamped, topics.GOAL, self._on_goal, qos.STATE)
        self.create_subscription(Path, topics.PATH, self._on_path, qos.STATE)
        self.create_service(SetBool, topics.SRV_ARM, self._srv_arm)
        self.create_service(Trigger, topics.SRV_TAKEOFF, self._trigger(self.core.takeoff))
        self.create_service(Trigger, topics.SRV_LAND, self._trigger(self.core.land))
        self.create_service(Trigger, topics.SRV_FOLLOW_CORRIDOR,
                            self._trigger(self.core.follow_corridor))
        self._period_s = 1.0 / self.config.rate_hz
        self._last_tick_s: float | None = None
        self._published_phase: Phase | None = None
        self.last_reason = ""
        self._timer = self.create_timer(self._period_s, self.tick)
        self._publish_phase()
        self.get_logger().info(
            f"{self.config.law} law at {self.config.rate_hz:.0f} Hz, mass "
            f"{self.config.vehicle.mass_kg:.3f} kg, max thrust "
            f"{self.config.vehicle.max_thrust_n:.2f} N")

    def now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    # --- inputs ------------------------------------------------------------------------------
    def _on_odometry(self, msg: Odometry) -> None:
        try:
            self.core.update_state(State.from_estimate(odometry_to_estimate(msg)))
        except (MessageConversionError, StateError) as exc:
            self._bad_input("odometry", exc)
            return
        self.diagnostics.health.tick("odometry", self.now_s())
        if self.config.tick_on_odometry:
            self.tick()

    def _on_offset(self, msg: Vector3Stamped) -> None:
        try:
            self.core.update_corridor_offset(vector3_to_offset(msg))
        except (MessageConversionError, StateError) as exc:
            self._bad_input("corridor_offset", exc)

    def _on_goal(self, msg: PoseStamped) -> None:
        try:
            point, yaw = pose_to_goal(msg)
            self._log_reply(self.core.goto(point, yaw, self.now_s()))
        except (MessageConversionError, ReferenceError) as exc:
            self._bad_input("goal", exc)

    def _on_path(self, msg: Path) -> None:
        try:
            self._log_reply(self.core.follow_path(path_to_waypoints(msg), self.now_s()))
        except (MessageConversionError, ReferenceError) as exc:
            self._bad_input("path", exc)

    def _bad_input(self, what: str, exc: Exception) -> None:
        self.diagnostics.health.count(f"bad {what}")
        self.get_logger().warn(f"ignored {what}: {exc}", throttle_duration_sec=5.0)

    # --- services ----------------------------------------------------------------------------
    def _srv_arm(self, request: SetBool.Request, response: SetBool.Response
                 ) -> SetBool.Response:
        reply = self.core.arm(bool(request.data), self.now_s())
        response.success, response.message = reply.ok, reply.message
        self._log_reply(reply)
        return response

    def _trigger(self, action: Any) -> Any:
        def handle(request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
            del request
            reply = action(self.now_s())
            response.success, response.message = reply.ok, reply.message
            self._log_reply(reply)
            return response
        return handle

    def _log_reply(self, reply: Reply) -> None:
        if reply.ok:
            self.get_logger().info(reply.message)
        else:
            self.get_logger().warn(f"refused: {reply.message}")
        self._publish_phase()

    # --- the tick ----------------------------------------------------------------------------
    def tick(self) -> None:
        now = self.now_s()
        t0 = time.perf_counter()
        result = self.core.tick(now)
        compute_ms = (time.perf_counter() - t0) * 1e3
        self._cmd_pub.publish(command_to_joy(result.command, self.config.frame_id))
        if result.setpoint is not None:
            self._setpoint_pub.publish(setpoint_to_pose(result.setpoint, now, "world"))
        health = self.diagnostics.health
        health.tick("tick", now)
        health.sample("compute_ms", compute_ms)
        if self._last_tick_s is not None and now > self._last_tick_s:
            health.sample("period_jitter_ms", abs(now - self._last_tick_s - self._period_s)
                          * 1e3)
        self._last_tick_s = now
        if result.phase is Phase.FAILSAFE:
            health.count("failsafe ticks")
            self.get_logger().warn(result.reason, throttle_duration_sec=2.0)
        elif result.reason.startswith("takeoff aborted"):
            health.count("takeoff aborts")
            self.get_logger().error(result.reason)
        self.last_reason = result.reason
        self._publish_phase()

    def _publish_phase(self) -> None:
        if self.core.phase is not self._published_phase:
            self._published_phase = self.core.phase
            self._phase_pub.publish(String(data=self.core.phase.value))

    def _status(self, now_s: float) -> tuple[Level, str, dict[str, str]]:
        extra = {"phase": self.core.phase.value, "reason": self.last_reason,
                 "law": self.config.law}
        if self.core.phase is Phase.FAILSAFE:
            return Level.WARN, f"failsafe: {self.last_reason}", extra
        if self.core.phase.airborne and not self.core.odometry_fresh(now_s):
            return Level.WARN, "odometry stale", extra
        return Level.OK, self.core.phase.value, extra


CONFIG = PositionControllerConfig
NODE = PositionControllerNode


def main(args: list[str] | None = None) -> int:
    return run_node(PositionControllerNode, args)
