"""A watcher node for the demo: the mission phase and a one-line status of the flight.

It subscribes to what the status line needs and nothing at a control rate: mission/phase
(latched), /diagnostics (every node's figures at 1 Hz: the sim's position, time and
real-time factor, the controller's odometry and tick rates), vision/corridor_offset (the
vision's output, 15-30 Hz) and sim/contact (events). Ground truth, odometry and commands
(100-300 Hz each) are not watched: the flight report reads them from the bag. Each extra
subscriber of a reliable 200 Hz topic costs its publisher a delivery per message as well.
"""

from __future__ import annotations

import contextlib
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, Vector3Stamped
from rclpy.node import Node
from std_msgs.msg import String

from uav_corridor.common.corridor import CorridorGeometry
from uav_corridor.ros import qos, topics
from uav_corridor.ros.conversions.stamps import stamp_to_s
from uav_corridor.util.health import RateMeter

#: status-line rate -> (node, /diagnostics key) it is read from
DIAGNOSED_RATES = {"odometry": ("position_controller", "odometry rate (Hz)"),
                   "command": ("position_controller", "tick rate (Hz)")}


class FlightMonitor(Node):
    def __init__(self, corridor: CorridorGeometry, **node_kwargs: Any) -> None:
        super().__init__("demo_monitor", **node_kwargs)
        self.corridor = corridor
        self.phase = ""
        self.position: tuple[float, float, float] | None = None
        self.sim_time_s = 0.0
        self.offset: tuple[float, float] | None = None
        self.contacts = 0
        self.sim_rtf = ""
        self.vision_rate = RateMeter()
        self.diagnostics: dict[str, dict[str, str]] = {}  # node -> its newest values
        self.create_subscription(String, topics.MISSION_PHASE, self._on_phase, qos.LATCHED)
        self.create_subscription(Vector3Stamped, topics.CORRIDOR_OFFSET, self._on_offset,
                                 qos.STATE)
        self.create_subscription(PointStamped, topics.SIM_CONTACT, self._on_contact, qos.STATE)
        self.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self._on_diagnostics,
                                 qos.DIAGNOSTICS)

    def _on_phase(self, msg: String) -> None:
        self.phase = msg.data

    def _on_offset(self, msg: Vector3Stamped) -> None:
        self.offset = (msg.vector.y, msg.vector.z)
        stamp_s = stamp_to_s(msg.header.stamp)
        self.vision_rate.tick(stamp_s)
        self.sim_time_s = max(self.sim_time_s, stamp_s)

    def _on_contact(self, _msg: PointStamped) -> None:
        self.contacts += 1

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            self.diagnostics[status.name] = values
            if status.name == "sim_node":
                self._on_sim(values)

    def _on_sim(self, values: dict[str, str]) -> None:
        self.sim_rtf = values.get("real-time factor", self.sim_rtf)
        with contextlib.suppress(KeyError, ValueError):
            self.sim_time_s = max(self.sim_time_s, float(values["sim time (s)"]))
        with contextlib.suppress(KeyError, ValueError):
            x, y, z = (float(v) for v in values["position (m)"].split())
            self.position = (x, y, z)

    def rate_hz(self, name: str) -> float | None:
        """A status-line rate: vision measured here, the others from /diagnostics."""
        if name == "vision":
            return self.vision_rate.rate_hz(self.sim_time_s)
        node, key = DIAGNOSED_RATES[name]
        try:
            return float(self.diagnostics.get(node, {})[key])
        except (KeyError, ValueError):
            return None

    def status_line(self) -> str:
        t = self.sim_time_s
        parts = [f"t {t:6.1f} s", f"{self.phase or 'starting':<12.12}"]
        if self.position is not None:
            x, y, z = self.position
            c = self.corridor.to_corridor(self.position)
            parts.append(f"pos ({x:5.2f}, {y:+5.2f}, {z:4.2f}) m")
            if 0 <= c[0] <= self.corridor.length_m:
                y_r = c[1] / self.corridor.half_width_m
                parts.append(f"corridor x {c[0]:4.1f} m, true y_r {y_r:+.2f}")
        if self.offset is not None:
            parts.append(f"vision y_r {self.offset[0]:+.2f} z_r {self.offset[1]:+.2f}")
        rates = []
        for name in ("odometry", "command", "vision"):
            rate = self.rate_hz(name)
            rates.append(f"{name} {'  ?' if rate is None else f'{rate:3.0f}'}Hz")
        parts.append(" ".join(rates))
        if self.sim_rtf:
            parts.append(f"rtf {self.sim_rtf}")
        if self.contacts:
            parts.append(f"CONTACTS {self.contacts}")
        return " | ".join(parts)
