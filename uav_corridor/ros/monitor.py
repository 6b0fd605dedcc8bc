"""A watcher node for the demo: the mission phase and a one-line status of the flight.

It only subscribes (mission/phase, sim/ground_truth, state/odometry, vision/corridor_offset,
cmd/attitude_thrust, sim/contact, /diagnostics) and keeps the newest values.
"""

from __future__ import annotations

from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, Vector3Stamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from sensor_msgs.msg import Joy
from std_msgs.msg import String

from uav_corridor.common.corridor import CorridorGeometry
from uav_corridor.ros import qos, topics
from uav_corridor.ros.conversions.stamps import stamp_to_s
from uav_corridor.util.health import RateMeter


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
        self.rates = {"odometry": RateMeter(), "command": RateMeter(), "vision": RateMeter()}
        self.create_subscription(String, topics.MISSION_PHASE, self._on_phase, qos.LATCHED)
        self.create_subscription(Odometry, topics.SIM_GROUND_TRUTH, self._on_truth, qos.STATE)
        self.create_subscription(Odometry, topics.ODOMETRY, self._tick("odometry"), qos.STATE)
        self.create_subscription(Joy, topics.COMMAND, self._tick("command"), qos.COMMAND)
        self.create_subscription(Vector3Stamped, topics.CORRIDOR_OFFSET, self._on_offset,
                                 qos.STATE)
        self.create_subscription(PointStamped, topics.SIM_CONTACT, self._on_contact, qos.STATE)
        self.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self._on_diagnostics,
                                 qos.DIAGNOSTICS)

    def _on_phase(self, msg: String) -> None:
        self.phase = msg.data

    def _on_truth(self, msg: Odometry) -> None:
        p = msg.pose.pose.position
        self.position = (p.x, p.y, p.z)
        self.sim_time_s = stamp_to_s(msg.header.stamp)

    def _tick(self, key: str) -> Any:
        def callback(msg: Any) -> None:
            self.rates[key].tick(stamp_to_s(msg.header.stamp))
        return callback

    def _on_offset(self, msg: Vector3Stamped) -> None:
        self.offset = (msg.vector.y, msg.vector.z)
        self.rates["vision"].tick(stamp_to_s(msg.header.stamp))

    def _on_contact(self, _msg: PointStamped) -> None:
        self.contacts += 1

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name == "sim_node":
                values = {kv.key: kv.value for kv in status.values}
                self.sim_rtf = values.get("real-time factor", self.sim_rtf)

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
        rates = " ".join(f"{k} {m.rate_hz(t):3.0f}Hz" for k, m in self.rates.items())
        parts.append(rates)
        if self.sim_rtf:
            parts.append(f"rtf {self.sim_rtf}")
        if self.contacts:
            parts.append(f"CONTACTS {self.contacts}")
        return " | ".join(parts)
