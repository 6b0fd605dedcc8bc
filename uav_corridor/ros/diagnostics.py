"""Publish a node's Health on /diagnostics at 1 Hz (diagnostic_msgs/DiagnosticArray)."""

from __future__ import annotations

from collections.abc import Callable

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node

from uav_corridor.ros import qos
from uav_corridor.util.health import Health, HealthReport, Level

DIAGNOSTICS_TOPIC = "/diagnostics"


def to_status(report: HealthReport, hardware_id: str) -> DiagnosticStatus:
    return DiagnosticStatus(
        level=bytes([int(report.level)]), name=report.name, message=report.message,
        hardware_id=hardware_id,
        values=[KeyValue(key=k, value=v) for k, v in report.values.items()])


class DiagnosticsPublisher:
    """Owns a node's `Health` and publishes it once per period.

    `status` is called at each publication and returns (level, message, extra values); by
    default the node is OK.
    """

    def __init__(self, node: Node, period_s: float = 1.0, hardware_id: str = "",
                 status: Callable[[float], tuple[Level, str, dict[str, str]]] | None = None
                 ) -> None:
        self._node = node
        self.health = Health(name=f"{node.get_name()}")
        self._hardware_id = hardware_id or node.get_fully_qualified_name()
        self._status = status
        self._pub = node.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, qos.DIAGNOSTICS)
        self._timer = node.create_timer(period_s, self.publish)

    def now_s(self) -> float:
        return self._node.get_clock().now().nanoseconds * 1e-9

    def report(self) -> HealthReport:
        now = self.now_s()
        if self._status is None:
            return self.health.report(now)
        level, message, extra = self._status(now)
        return self.health.report(now, level, message, extra)

    def publish(self) -> None:
        msg = DiagnosticArray()
        msg.header.stamp = self._node.get_clock().now().to_msg()
        msg.status = [to_status(self.report(), self._hardware_id)]
        self._pub.publish(msg)
