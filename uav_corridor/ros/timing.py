"""The period jitter of a node's fast timers, on the wall clock, in its own /diagnostics.

`instrument_timers(node)` wraps the callback of every timer of at most FAST_TIMER_MAX_S
period (the controller's 200 Hz tick, the radio's DSM2 frames, the observer's predictions):
each call samples |wall time since the previous call - period| into the node's
`diagnostics.health` (the package's DiagnosticsPublisher convention) as
`timer <period> ms wall jitter_ms` (p50/p99 over its last 1000 calls). Wall time is what a
vehicle sees; on a sim-time timer it means something only while the sim runs at real time
(free-running), not in lockstep or fast mode. `run_node` and the container call it once the
node is built; timers made later are not measured. Costs a few microseconds per call.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from rclpy.node import Node

FAST_TIMER_MAX_S = 0.02


def jitter_key(period_s: float) -> str:
    return f"timer {period_s * 1e3:g} ms wall jitter_ms"


def instrument_timers(node: Node) -> int:
    """Wrap the node's fast timers (once); the number wrapped. A node without
    `diagnostics.health` is left alone."""
    health = getattr(getattr(node, "diagnostics", None), "health", None)
    if health is None:
        return 0
    wrapped = 0
    for timer in node.timers:
        period_s = timer.timer_period_ns * 1e-9
        if not 0 < period_s <= FAST_TIMER_MAX_S or getattr(timer.callback, "jitter_probe",
                                                           False):
            continue
        timer.callback = _probe(timer.callback, period_s, health, jitter_key(period_s))
        wrapped += 1
    return wrapped


def _probe(callback: Callable[[], Any], period_s: float, health: Any, key: str
           ) -> Callable[[], Any]:
    last: list[float] = []

    def probed() -> Any:
        now = time.monotonic()
        if last:
            health.sample(key, abs(now - last[0] - period_s) * 1e3)
            last[0] = now
        else:
            last.append(now)
        return callback()

    probed.jitter_probe = True  # type: ignore[attr-defined]
    return probed
