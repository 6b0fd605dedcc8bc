"""Wake a node's executor from one of the node's own threads (a capture or reader thread).

`Wakeup(node, callback).trigger()` runs `callback` once on the executor's thread, soon;
triggers that come while one is pending are merged into it. It posts a task to the node's
executor (`Executor.create_task`, thread-safe in rclpy's Python executors and in the
EventsExecutor), where a guard condition would tie the node to the Python executors: the
EventsExecutor refuses guard conditions. A trigger that comes before the node is added to an
executor is kept: a one-shot steady-clock timer runs the callback once spinning starts (as
a guard condition triggered early would). After the executor shut down, a trigger does
nothing and returns False.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

from rclpy.clock import Clock, ClockType
from rclpy.node import Node

#: when the first turn of spinning runs a trigger that came before there was an executor
EARLY_TRIGGER_CHECK_S = 0.02


class Wakeup:
    def __init__(self, node: Node, callback: Callable[[], None]) -> None:
        self._node = node
        self._callback = callback
        self._pending = threading.Event()
        self._early = threading.Event()
        self._first_turn = node.create_timer(EARLY_TRIGGER_CHECK_S, self._on_first_turn,
                                             clock=Clock(clock_type=ClockType.STEADY_TIME))

    def trigger(self) -> bool:
        """Ask for one run of the callback on the executor's thread; False if the node has
        no executor (yet, or any more)."""
        if self._pending.is_set():
            return True
        executor = self._node.executor
        if executor is None:
            self._early.set()
            return False
        self._pending.set()
        try:
            executor.create_task(self._run)
        except Exception:  # an executor shut down under us (rclpy raises several kinds)
            self._pending.clear()
            return False
        return True

    def _run(self) -> None:
        self._pending.clear()  # a trigger from now on asks for another run
        self._callback()

    def _on_first_turn(self) -> None:
        self._first_turn.cancel()  # not destroyed inside its own callback
        if self._early.is_set():
            self._early.clear()
            self._callback()
