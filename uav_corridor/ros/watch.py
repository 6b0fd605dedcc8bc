"""Following a running graph from a tool (the demo, the fault flights, the soak benchmark).

`watching(corridor)` gives the demo's `FlightMonitor` (mission phase, vision offsets and
every node's newest /diagnostics values, among them the sim's position, time and rates) on
a Context of its own, without signal handlers (the tool keeps its own); the caller spins
it (`watch.spin_once`) between its own checks. It runs on the EventsExecutor: one turn
takes what is waiting, cheaply.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from dataclasses import dataclass

import rclpy
from rclpy.executors import Executor

from uav_corridor.common.corridor import CorridorGeometry
from uav_corridor.ros.monitor import FlightMonitor
from uav_corridor.ros.runner import make_executor

#: callbacks one turn may run after the first (what arrived while the tool was busy)
DRAIN_PER_TURN = 20


@dataclass
class Watch:
    monitor: FlightMonitor
    executor: Executor

    @property
    def diagnostics(self) -> dict[str, dict[str, str]]:
        """node -> its newest /diagnostics values."""
        return self.monitor.diagnostics

    def spin_once(self, timeout_s: float) -> None:
        """Wait up to `timeout_s` for a callback, then run what else is waiting."""
        self.executor.spin_once(timeout_sec=timeout_s)
        for _ in range(DRAIN_PER_TURN):
            self.executor.spin_once(timeout_sec=0.0)

    def value(self, node: str, key: str) -> str | None:
        """A figure of a node's newest /diagnostics (None before it reported it)."""
        return self.diagnostics.get(node, {}).get(key)


@contextlib.contextmanager
def watching(corridor: CorridorGeometry) -> Iterator[Watch]:
    context = rclpy.context.Context()
    rclpy.init(context=context, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    monitor = FlightMonitor(corridor, context=context)
    executor = make_executor("events", context)
    executor.add_node(monitor)
    try:
        yield Watch(monitor, executor)
    finally:
        executor.shutdown()
        monitor.destroy_node()
        rclpy.try_shutdown(context=context)
