"""mission_node: flies the corridor mission through the position controller's services.

Watches `controller/phase` (every change, in order: a restart's "starting" must not be
missed) and `state/odometry`, calls `controller/arm`, `takeoff`, `follow_corridor` and
`land` when the MissionSequencer says so (and, for repeated passes, publishes the way back
on `controller/path`), and publishes the mission's own phase on `mission/phase` (latched),
which the demo and the flight report use; "failed: <reason>" names a
`mission.sequencer.MissionFailure`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from nav_msgs.msg import Odometry, Path
from rclpy.client import Client
from rclpy.node import Node
from std_msgs.msg import String
from std_srvs.srv import SetBool, Trigger

from uav_corridor.mission.sequencer import MissionPhase, MissionPlan, MissionSequencer, Request
from uav_corridor.ros import qos, topics
from uav_corridor.ros.conversions.path import waypoints_to_path
from uav_corridor.ros.conversions.stamps import stamp_to_s
from uav_corridor.ros.diagnostics import DiagnosticsPublisher
from uav_corridor.ros.parameters import declare_config
from uav_corridor.ros.runner import run_node
from uav_corridor.util.config import param
from uav_corridor.util.health import Level


@dataclass(frozen=True)
class MissionNodeConfig:
    rate_hz: float = param(20.0, "how often the mission is advanced", min=1.0, max=200.0,
                           unit="Hz")
    odometry_timeout_s: float = param(0.2, "odometry older than this is not fresh",
                                      min=0.01, unit="s")
    plan: MissionPlan = field(default_factory=MissionPlan)


class MissionNode(Node):
    def __init__(self, **node_kwargs: Any) -> None:
        super().__init__("mission_node", **node_kwargs)
        self.config = declare_config(self, MissionNodeConfig)
        self.core = MissionSequencer(self.config.plan)
        self.diagnostics = DiagnosticsPublisher(self, status=self._status)
        self._controller_phase = ""
        self._odometry_s: float | None = None
        self._position: tuple[float, float, float] | None = None
        self._published = ""
        self._phase_pub = self.create_publisher(String, topics.MISSION_PHASE, qos.LATCHED)
        self._path_pub = self.create_publisher(Path, topics.PATH, qos.STATE)
        self.create_subscription(String, topics.CONTROLLER_PHASE, self._on_phase, qos.PHASES)
        self.create_subscription(Odometry, topics.ODOMETRY, self._on_odometry, qos.STATE)
        self._service_clients: dict[str, Client] = {
            "arm": self.create_client(SetBool, topics.SRV_ARM),
            "takeoff": self.create_client(Trigger, topics.SRV_TAKEOFF),
            "follow_corridor": self.create_client(Trigger, topics.SRV_FOLLOW_CORRIDOR),
            "land": self.create_client(Trigger, topics.SRV_LAND),
        }
        # the way back of the corridor plan is the same service, called at the far end
        self._service_clients["follow_corridor_back"] = \
            self._service_clients["follow_corridor"]
        self._publish_phase()
        self.create_timer(1.0 / self.config.rate_hz, self._tick)

    def _now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_phase(self, msg: String) -> None:
        self._controller_phase = msg.data
        self.core.observe_controller(msg.data)

    def _on_odometry(self, msg: Odometry) -> None:
        self._odometry_s = stamp_to_s(msg.header.stamp)
        p = msg.pose.pose.position
        position = (p.x, p.y, p.z)
        self._position = position if all(math.isfinite(v) for v in position) else None

    def _tick(self) -> None:
        now = self._now_s()
        fresh = self._odometry_s is not None and \
            now - self._odometry_s <= self.config.odometry_timeout_s
        request = self.core.update(now, self._controller_phase, fresh,
                                   self._position if fresh else None)
        if request is not None:
            self._call(request)
        self._publish_phase()

    def _call(self, request: Request) -> None:
        if request.service == "return":  # a path, not a service: the controller's phase says
            self._publish_path(request.waypoints)  # whether it is flown
            self.core.on_reply(request, True, "path published", self._now_s())
            return
        client = self._service_clients[request.service]
        if not client.service_is_ready():
            self.core.on_reply(request, False, "service not available", self._now_s())
            return
        call = SetBool.Request(data=True) if request.service == "arm" else Trigger.Request()
        self.get_logger().info(f"mission: calling {request.service}")
        future = client.call_async(call)
        future.add_done_callback(lambda f: self._replied(request, f))

    def _replied(self, request: Request, future: Any) -> None:
        try:
            result = future.result()
            success, message = bool(result.success), str(result.message)
        except Exception as exc:  # a failed call is a refused request, never a crash
            success, message = False, f"call failed: {exc}"
        if not success:
            self.diagnostics.health.count("refused requests")
            self.get_logger().warn(f"{request.service} refused: {message}",
                                   throttle_duration_sec=2.0)
        self.core.on_reply(request, success, message, self._now_s())
        self._publish_phase()

    def _publish_path(self, waypoints: tuple[tuple[float, float, float], ...]) -> None:
        self.get_logger().info(f"mission: flying back through {len(waypoints)} waypoints")
        self._path_pub.publish(waypoints_to_path(waypoints, self._now_s()))

    def _publish_phase(self) -> None:
        phase = self.core.phase
        text = phase.value if phase is not MissionPhase.FAILED else \
            f"failed: {self.core.reason}"
        if text != self._published:
            self._published = text
            self._phase_pub.publish(String(data=text))
            self.get_logger().info(f"mission phase: {text}")

    def _status(self, _now_s: float) -> tuple[Level, str, dict[str, str]]:
        core = self.core
        level = Level.ERROR if core.phase is MissionPhase.FAILED else Level.OK
        return level, self._published, {
            "controller phase": self._controller_phase, "failsafes": str(core.failsafes),
            "takeoff aborts": str(core.takeoff_aborts), "passes": str(core.passes + 1),
            "controller restarts": str(core.controller_restarts),
            "not flying stops": str(core.not_flying_stops), "rearms": str(core.rearms),
            "failure": core.failure.name.lower() if core.failure else ""}


CONFIG = MissionNodeConfig
NODE = MissionNode


def main(args: list[str] | None = None) -> int:
    return run_node(MissionNode, args)
