"""position_controller: odometry + reference -> attitude/thrust command at 200 Hz.

Subscribes `/state/odometry` (world -> base_link), `/vision/corridor_offset`,
`/controller/goal`, `/controller/path`, `/vehicle/arming` (latched); publishes
`/cmd/attitude_thrust` (Joy, layout in conversions.command.COMMAND_AXES, stamp = odometry
stamp used) every tick but none while `starting`, and `/controller/phase` (latched) on
change; serves `/controller/arm`, `/takeoff`, `/land`, `/follow_corridor`. Timing and
events go to /diagnostics. The law, phases and failsafes: `uav_corridor.control`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import Any

from geometry_msgs.msg import PoseStamped, Vector3Stamped
from nav_msgs.msg import Odometry, Path
from rclpy.node import Node
from sensor_msgs.msg import Joy
from std_msgs.msg import String
from std_srvs.srv import SetBool, Trigger

from uav_corridor.common.corridor import CorridorParams
from uav_corridor.control.arming import VehicleArming
from uav_corridor.control.config import vehicle_of_platform
from uav_corridor.control.controller import (
    ControllerConfig,
    Phase,
    PositionController,
    Reply,
    State,
    StateError,
    TickResult,
)
from uav_corridor.control.status import detail, status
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
    return replace(config, vehicle=vehicle_of_platform(config.platform)) if config.platform \
        else config


class PositionControllerNode(Node):
    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__("position_controller", **node_kwargs)
        self.config = resolve_vehicle(declare_config(self, PositionControllerConfig))
        self.core = PositionController(self.config, self.config.corridor.geometry())
        self.diagnostics = DiagnosticsPublisher(self, status=lambda now: status(self.core, now))
        self._cmd_pub = self.create_publisher(Joy, topics.COMMAND, qos.COMMAND)
        self._phase_pub = self.create_publisher(String, topics.CONTROLLER_PHASE, qos.PHASES)
        self._setpoint_pub = self.create_publisher(PoseStamped, topics.CONTROLLER_SETPOINT,
                                                   qos.STATE)
        self.create_subscription(Odometry, topics.ODOMETRY, self._on_odometry, qos.STATE)
        self.create_subscription(Vector3Stamped, topics.CORRIDOR_OFFSET, self._on_offset,
                                 qos.STATE)
        self.create_subscription(PoseStamped, topics.GOAL, self._on_goal, qos.STATE)
        self.create_subscription(Path, topics.PATH, self._on_path, qos.STATE)
        self.create_subscription(String, topics.VEHICLE_ARMING, self._on_arming, qos.LATCHED)
        core = self.core
        for srv, name, action in (
                (SetBool, topics.SRV_ARM, lambda r, t: core.arm(bool(r.data), t)),
                (Trigger, topics.SRV_TAKEOFF, lambda _r, t: core.takeoff(t)),
                (Trigger, topics.SRV_LAND, lambda _r, t: core.land(t)),
                (Trigger, topics.SRV_FOLLOW_CORRIDOR, lambda _r, t: core.follow_corridor(t))):
            self.create_service(srv, name, self._serve(action))
        self._period_s = 1.0 / self.config.rate_hz
        self._last_tick_s: float | None = None
        self._published_phase: Phase | None = None
        self._timer = self.create_timer(self._period_s, self.tick)
        self._publish_phase()
        v = self.config.vehicle
        self.get_logger().info(f"{self.config.law} law at {self.config.rate_hz:.0f} Hz, mass "
                               f"{v.mass_kg:.3f} kg, max thrust {v.max_thrust_n:.2f} N")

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
        self._request("corridor_offset",
                      lambda: self.core.update_corridor_offset(vector3_to_offset(msg)))

    def _on_goal(self, msg: PoseStamped) -> None:
        self._request("goal", lambda: self.core.goto(*pose_to_goal(msg), self.now_s()))

    def _on_path(self, msg: Path) -> None:
        self._request("path", lambda: self.core.follow_path(path_to_waypoints(msg),
                                                            self.now_s()))

    def _request(self, what: str, action: Any) -> None:
        """An input that is a request (a Reply to log) or an update (None)."""
        try:
            reply = action()
        except ValueError as exc:  # MessageConversionError, ReferenceError, StateError...
            self._bad_input(what, exc)
            return
        if reply is not None:
            self._log_reply(reply)

    def _on_arming(self, msg: String) -> None:
        self._request("vehicle arming", lambda: self.core.update_vehicle_arming(
            VehicleArming.parse(msg.data), self.now_s()))

    def _bad_input(self, what: str, exc: Exception) -> None:
        self.diagnostics.health.count(f"bad {what}")
        self.get_logger().warn(f"ignored {what}: {exc}", throttle_duration_sec=5.0)

    def _serve(self, action: Any) -> Any:
        def handle(request: Any, response: Any) -> Any:
            reply = action(request, self.now_s())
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
        if result.command is not None:  # none while starting: radio_bridge's failsafe acts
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
        self._report(result)
        self._publish_phase()

    def _report(self, result: TickResult) -> None:
        """Count and log what the operator must know about (the core counts the events)."""
        health, log = self.diagnostics.health, self.get_logger()
        if result.phase is Phase.FAILSAFE:
            health.count("failsafe ticks")
            log.warn(result.text, throttle_duration_sec=2.0)
        for name, count in self.core.counts().items():
            if count > health.counters[name]:
                health.count(name, count - health.counters[name])
                log.error(f"{result.text}{detail(self.core)}")

    def _publish_phase(self) -> None:
        if self.core.phase is not self._published_phase:
            self._published_phase = self.core.phase
            self._phase_pub.publish(String(data=self.core.phase.value))


CONFIG = PositionControllerConfig
NODE = PositionControllerNode


def main(args: list[str] | None = None) -> int:
    return run_node(PositionControllerNode, args)
