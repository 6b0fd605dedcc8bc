"""Following a running graph from a tool (the demo, the fault flights, the soak benchmark).

`watching(corridor)` gives the demo's `FlightMonitor` (mission phase, ground truth, rates)
and the newest /diagnostics values of every node, on a Context of their own; the caller
spins it (`watch.spin_once`) between its own checks.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from dataclasses import dataclass, field

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import SingleThreadedExecutor

from uav_corridor.common.corridor import CorridorGeometry
from uav_corridor.ros import qos, topics
from uav_corridor.ros.monitor import FlightMonitor


@dataclass
class Watch:
    monitor: FlightMonitor
    executor: SingleThreadedExecutor
    diagnostics: dict[str, dict[str, str]] = field(default_factory=dict)  # node -> values

    def spin_once(self, timeout_s: float) -> None:
        self.executor.spin_once(timeout_sec=timeout_s)

    def value(self, node: str, key: str) -> str | None:
        """A figure of a node's newest /diagnostics (None before it reported it)."""
        return self.diagnostics.get(node, {}).get(key)

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            self.diagnostics[status.name] = {kv.key: kv.value for kv in status.values}


@contextlib.contextmanager
def watching(corridor: CorridorGeometry) -> Iterator[Watch]:
    context = rclpy.context.Context()
    rclpy.init(context=context, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    monitor = FlightMonitor(corridor, context=context)
    executor = SingleThreadedExecutor(context=context)
    watch = Watch(monitor, executor)
    monitor.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, watch._on_diagnostics,
                                qos.DIAGNOSTICS)
    executor.add_node(monitor)
    try:
        yield watch
    finally:
        executor.shutdown()
        monitor.destroy_node()
        rclpy.try_shutdown(context=context)
