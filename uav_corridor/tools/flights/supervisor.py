"""Run a graph, watch it, stop it: the one loop of the demo, the soak and the fault flights.

`Supervisor(spec, log_dir, corridor, wall_limit_s=...).run(tick)` starts the graph's node
processes (`graph.runner.GraphRunner`), follows the flight over ROS (`ros.watch`: mission
phase, ground truth, /diagnostics), prints a status line now and then, and ends the flight
when the mission is done or failed, a node died, nothing started, the wall-clock limit is
reached or (with `interruptible`) Ctrl-C / SIGTERM arrives. A flight's own logic runs in
`tick(watch, wall_s)` on every turn: it may inject faults, kill nodes through
`supervisor.runner`, sample figures, and return a reason to stop ("" to go on). Node events
(started, restarted, failed) reach `on_event`. The processes are always stopped cleanly.
"""

from __future__ import annotations

import signal
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from uav_corridor.common.corridor import CorridorGeometry
from uav_corridor.graph.runner import GraphRunner, NodeEvent, tail
from uav_corridor.graph.spec import GraphSpec
from uav_corridor.ros.watch import Watch, watching

#: how long to wait for the nodes to come up and the mission to start, wall clock
STARTUP_S = 90.0

Tick = Callable[[Watch, float], str]


@dataclass
class FlightEnd:
    """How a supervised flight ended."""

    phase: str                    # the mission phase at the end ("" if it never started)
    reason: str                   # why the watch loop stopped
    failure: str = ""             # what went wrong, "" when the flight ended normally
    interrupted: bool = False     # Ctrl-C / SIGTERM
    wall_s: float = 0.0
    exit_codes: dict[str, int | None] = field(default_factory=dict)
    failed_log: list[str] = field(default_factory=list)  # tail of a dead node's log

    @property
    def mission_done(self) -> bool:
        return self.phase.startswith("done") and not self.failure


class Supervisor:
    def __init__(self, spec: GraphSpec, log_dir: Path, corridor: CorridorGeometry, *,
                 wall_limit_s: float, startup_s: float = STARTUP_S,
                 status: Callable[[str], None] | None = None, status_period_s: float = 0.5,
                 stop_at_mission_end: bool = True, interruptible: bool = False,
                 spin_s: float = 0.05) -> None:
        self.runner = GraphRunner(spec, log_dir)
        self.corridor = corridor
        self.wall_limit_s = wall_limit_s
        self.startup_s = startup_s
        self.status = status
        self.status_period_s = status_period_s
        self.stop_at_mission_end = stop_at_mission_end
        self.interruptible = interruptible
        self.spin_s = spin_s
        self._interrupted = False

    def run(self, tick: Tick | None = None,
            on_event: Callable[[NodeEvent, float], None] | None = None) -> FlightEnd:
        previous: dict[int, Any] = {}
        if self.interruptible:
            previous = {s: signal.signal(s, self._interrupt)
                        for s in (signal.SIGINT, signal.SIGTERM)}
        started = time.monotonic()
        end = FlightEnd("", "not started")
        try:
            self.runner.start()
            with watching(self.corridor) as watch:
                end = self._watch(watch, started, tick, on_event)
        finally:
            end.exit_codes = self.runner.stop()
            for sig, handler in previous.items():
                signal.signal(sig, handler)
        end.wall_s = time.monotonic() - started
        end.interrupted = self._interrupted
        dead = end.failure.split(" ", 1)[0]
        if dead in end.exit_codes:
            end.failed_log = list(tail(self.runner.run_of(dead).log_path))
        return end

    def _interrupt(self, _signum: int, _frame: object) -> None:
        self._interrupted = True

    def _watch(self, watch: Watch, started: float, tick: Tick | None,
               on_event: Callable[[NodeEvent, float], None] | None) -> FlightEnd:
        monitor = watch.monitor
        last_status = -float("inf")
        try:
            while True:
                watch.spin_once(self.spin_s)
                wall_s = time.monotonic() - started
                failure = ""
                for event in self.runner.poll():
                    if on_event is not None:
                        on_event(event, wall_s)
                    if event.kind == "failed":
                        failure = f"{event.name} exited with code {event.exit_code}"
                phase = monitor.phase
                if failure:
                    return FlightEnd(phase, failure, failure)
                if self._interrupted:
                    return FlightEnd(phase, "interrupted")
                if wall_s > self.wall_limit_s:
                    reason = f"time limit of {self.wall_limit_s:g} s reached in phase {phase!r}"
                    return FlightEnd(phase, reason, reason)
                if not phase.strip() and wall_s > self.startup_s:
                    reason = "the mission did not start (no mission/phase)"
                    return FlightEnd(phase, reason, reason)
                if self.stop_at_mission_end and phase.startswith(("done", "failed")):
                    return FlightEnd(phase, f"mission {phase}")
                reason = tick(watch, wall_s) if tick is not None else ""
                if reason:
                    return FlightEnd(monitor.phase, reason)
                if self.status is not None and wall_s - last_status >= self.status_period_s:
                    last_status = wall_s
                    self.status(monitor.status_line())
        finally:
            if self.status is not None:
                self.status("")


def print_status(line: str) -> None:
    """A `status` callback: the status line, rewritten in place ("" ends it)."""
    print("\r" + line[:160].ljust(160) if line else "", end="" if line else "\n", flush=True)
