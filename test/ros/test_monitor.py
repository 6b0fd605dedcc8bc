"""The demo's monitor: only low-rate topics, the status line from /diagnostics and offsets."""

from __future__ import annotations

from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Vector3Stamped
from std_msgs.msg import String

from uav_corridor.common.corridor import CorridorGeometry
from uav_corridor.ros import qos, topics
from uav_corridor.ros.conversions.stamps import s_to_stamp
from uav_corridor.ros.monitor import FlightMonitor


def status(name: str, **values: str) -> DiagnosticStatus:
    return DiagnosticStatus(name=name, values=[KeyValue(key=k, value=v)
                                               for k, v in values.items()])


def test_the_monitor_watches_no_control_rate_topic(ros_context: Any) -> None:
    monitor = FlightMonitor(CorridorGeometry(), context=ros_context)
    try:
        watched = {sub.topic_name for sub in monitor.subscriptions}
        assert watched == {"/mission/phase", "/vision/corridor_offset", "/sim/contact",
                           "/diagnostics"}
    finally:
        monitor.destroy_node()


def test_the_status_line_comes_from_diagnostics_and_offsets(
        ros_context: Any, executor: Any, spin_until: Any) -> None:
    import rclpy

    corridor = CorridorGeometry()
    monitor = FlightMonitor(corridor, context=ros_context)
    source = rclpy.create_node("source", context=ros_context)
    for node in (monitor, source):
        executor.add_node(node)
    diag = source.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, qos.DIAGNOSTICS)
    phase = source.create_publisher(String, topics.MISSION_PHASE, qos.LATCHED)
    offsets = source.create_publisher(Vector3Stamped, topics.CORRIDOR_OFFSET, qos.STATE)
    x = corridor.origin_m[0] + 2.0
    msg = DiagnosticArray(status=[
        status("sim_node", **{"real-time factor": "0.98",
                                             "sim time (s)": "12.500",
                                             "position (m)": f"{x} 0.1 1.25"}),
        status("position_controller", **{"odometry rate (Hz)": "99.5",
                                         "tick rate (Hz)": "301.0"})])
    offset = Vector3Stamped()
    offset.header.stamp = s_to_stamp(12.4)
    offset.vector.y, offset.vector.z = 0.05, -0.02

    def seen() -> bool:
        diag.publish(msg)
        phase.publish(String(data="corridor"))
        offsets.publish(offset)
        return monitor.position is not None and monitor.offset is not None and \
            monitor.phase == "corridor"

    assert spin_until(seen, 20)
    line = monitor.status_line()
    assert "t   12.5 s" in line and "corridor" in line and "rtf 0.98" in line
    assert f"pos ({x:5.2f}, +0.10, 1.25) m" in line and "corridor x  2.0 m" in line
    assert "vision y_r +0.05 z_r -0.02" in line
    assert "odometry 100Hz" in line and "command 301Hz" in line
