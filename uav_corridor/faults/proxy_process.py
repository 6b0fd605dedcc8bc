"""The UDP fault proxy in a process of its own: the network of the closed loop.

In the harness's process the links would share the interpreter (and its lock) with rclpy
callbacks and the MJPEG relay, and every hiccup there would delay datagrams: faults nobody
scripted. Here the links run on their own; the harness sends faults over a pipe as their
phases begin (each answered once the links follow it), reads the Vicon wire clock from
shared memory and asks for the counters.
"""

from __future__ import annotations

import math
import multiprocessing
import multiprocessing.connection
import threading
from collections.abc import Sequence
from dataclasses import dataclass
from types import TracebackType
from typing import Any

from uav_corridor.faults.schedule import Fault, FaultSchedule, SimClock
from uav_corridor.faults.udp_proxy import (
    FaultProxy,
    LinkConfig,
    ProxyError,
    UdpFaultLink,
    vicon_frame_tap,
)

START_TIMEOUT_S = 30.0
REPLY_TIMEOUT_S = 5.0


@dataclass(frozen=True)
class LinkSpec:
    """A link, the name of the schedule it follows (links may share one), and whether its
    datagrams are Vicon frames that set the wire clock."""

    config: LinkConfig
    schedule: str
    vicon_clock: bool = False


class _SharedClock(SimClock):
    """A SimClock that also publishes its time to the parent through shared memory."""

    def __init__(self, shared: Any) -> None:
        super().__init__()
        self._shared = shared

    def observe(self, t_s: float) -> None:
        super().observe(t_s)
        self._shared.value = self.now()


def _serve(conn: multiprocessing.connection.Connection, specs: Sequence[LinkSpec],
           vicon_rate_hz: float, shared: Any) -> None:
    """The child: open the links, report their ports, then obey the pipe until 'stop'."""
    clock = _SharedClock(shared)
    schedules = {spec.schedule: FaultSchedule() for spec in specs}
    proxy = FaultProxy()
    try:
        for spec in specs:
            tap = vicon_frame_tap(clock.observe, vicon_rate_hz) if spec.vicon_clock else None
            proxy.add(UdpFaultLink(spec.config, schedules[spec.schedule], clock, tap))
    except ProxyError as exc:
        proxy.close()
        conn.send(("error", str(exc)))
        return
    proxy.start()
    conn.send(("ports", {name: link.port for name, link in proxy.links.items()}))
    try:
        while True:
            try:
                message = conn.recv()
            except EOFError:  # the parent is gone
                return
            if message[0] == "add":
                schedules[message[1]].add(message[2])
                conn.send(("added", None))
            elif message[0] == "counters":
                conn.send(("counters", proxy.counters()))
            elif message[0] == "stop":
                conn.send(("counters", proxy.counters()))
                return
    finally:
        proxy.close()


class ProxyProcess:
    """`ProxyProcess(specs).start()`; `port(name)`, `add(schedule, fault)`, `clock()`,
    `counters()`; `close()` returns the final counters."""

    def __init__(self, specs: Sequence[LinkSpec], vicon_rate_hz: float = 100.0) -> None:
        names = [s.config.name for s in specs]
        if len(set(names)) != len(names):
            raise ValueError(f"proxy link names must be unique, got {names}")
        self.specs = tuple(specs)
        self.vicon_rate_hz = vicon_rate_hz
        self._ctx = multiprocessing.get_context("spawn")  # no inherited threads or DDS
        self._shared = self._ctx.Value("d", -math.inf, lock=False)
        self._conn: multiprocessing.connection.Connection | None = None
        self._proc: Any = None
        self._ports: dict[str, int] = {}
        self._lock = threading.Lock()
        self.final_counters: dict[str, dict[str, int]] = {}

    def start(self) -> ProxyProcess:
        if self._proc is not None:
            return self
        parent, child = self._ctx.Pipe()
        self._proc = self._ctx.Process(target=_serve, name="fault-proxy", daemon=True,
                                       args=(child, self.specs, self.vicon_rate_hz,
                                             self._shared))
        self._proc.start()
        child.close()
        self._conn = parent
        if not parent.poll(START_TIMEOUT_S):
            self.close()
            raise ProxyError(0, f"the fault proxy did not start in {START_TIMEOUT_S:g} s")
        kind, payload = parent.recv()
        if kind == "error":
            self.close()
            raise ProxyError(0, payload)
        self._ports = payload
        return self

    def port(self, name: str) -> int:
        """The port clients of link `name` send to."""
        return self._ports[name]

    def clock(self) -> float:
        """Simulated time on the Vicon wire (-inf before the first frame)."""
        return float(self._shared.value)

    def add(self, schedule: str, fault: Fault) -> None:
        if schedule not in {s.schedule for s in self.specs}:
            raise KeyError(f"no proxy link follows schedule {schedule!r}")
        with self._lock:  # answered once the link follows it
            assert self._conn is not None, "start() the proxy first"
            self._conn.send(("add", schedule, fault))
            if not self._conn.poll(REPLY_TIMEOUT_S):
                raise ProxyError(0, "the fault proxy did not take the fault")
            self._conn.recv()

    def counters(self) -> dict[str, dict[str, int]]:
        with self._lock:
            if self._conn is None or self._proc is None or not self._proc.is_alive():
                return self.final_counters
            self._conn.send(("counters",))
            if not self._conn.poll(REPLY_TIMEOUT_S):
                return self.final_counters
            return self._conn.recv()[1]

    def close(self) -> dict[str, dict[str, int]]:
        with self._lock:
            conn, proc, self._conn = self._conn, self._proc, None
            if conn is not None:
                try:
                    conn.send(("stop",))
                    if conn.poll(REPLY_TIMEOUT_S):
                        self.final_counters = conn.recv()[1]
                except (OSError, EOFError):
                    pass
                conn.close()
            if proc is not None:
                proc.join(REPLY_TIMEOUT_S)
                if proc.is_alive():
                    proc.terminate()
                    proc.join(REPLY_TIMEOUT_S)
        return self.final_counters

    def __enter__(self) -> ProxyProcess:
        return self.start()

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()
