"""ros.runner with the EventsExecutor (and the Python executors): timers on wall and sim time,
services, wake-ups from other threads (the guard conditions' replacement), the fallback for
nodes with guard conditions, and shutdown of a node process by SIGINT and SIGTERM."""

from __future__ import annotations

import contextlib
import itertools
import signal
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

import pytest
from builtin_interfaces.msg import Time
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger

from uav_corridor.ros.runner import (
    EXECUTOR_ENV,
    ExecutorChoiceError,
    events_incompatibility,
    executor_kind,
    executor_kind_for,
    make_executor,
    spin,
)
from uav_corridor.ros.testing import spin_until
from uav_corridor.ros.wakeup import Wakeup

KINDS = ("events", "single")


class Spun:
    """An executor of one kind and the nodes a test made on it (destroyed at the end)."""

    def __init__(self, kind: str, context: Any) -> None:
        self.kind, self.context = kind, context
        self.executor = make_executor(kind, context)
        self.nodes: list[Node] = []

    def node(self, name: str, add: bool = True, **kwargs: Any) -> Node:
        node = Node(name, context=self.context, **kwargs)
        self.nodes.append(node)
        if add:
            self.executor.add_node(node)
        return node

    def until(self, predicate: Callable[[], bool], timeout_s: float = 20.0) -> bool:
        return spin_until(self.executor, predicate, timeout_s, step_s=0.05)


@pytest.fixture(params=KINDS)
def spun(request: pytest.FixtureRequest, ros_context: Any) -> Iterator[Spun]:
    holder = Spun(request.param, ros_context)
    try:
        yield holder
    finally:
        holder.executor.shutdown()
        for node in holder.nodes:
            node.destroy_node()


def test_executor_choice_from_the_environment() -> None:
    assert executor_kind({}) == "events"
    assert executor_kind({EXECUTOR_ENV: " Single "}) == "single"
    with pytest.raises(ExecutorChoiceError, match="one of events, single, multi"):
        executor_kind({EXECUTOR_ENV: "fast"})


def test_a_wall_timer_fires_at_its_period(spun: Spun) -> None:
    node = spun.node("wall_timer")
    ticks: list[float] = []
    created = time.monotonic()
    node.create_timer(0.01, lambda: ticks.append(time.monotonic()))
    assert spun.until(lambda: len(ticks) >= 20)
    # the k-th tick is due (k + 1) periods after the timer was made: never earlier
    assert all(t >= created + 0.01 * (k + 1) - 1e-3 for k, t in enumerate(ticks))


def test_a_sim_time_timer_follows_clock(spun: Spun) -> None:
    node = spun.node("sim_timer",
                    parameter_overrides=[Parameter("use_sim_time", value=True)])
    source = spun.node("clock_source")
    clock_pub = source.create_publisher(Clock, "/clock", 10)
    ticks: list[int] = []
    node.create_timer(0.1, lambda: ticks.append(node.get_clock().now().nanoseconds))
    sim_ns = [0]

    def advance() -> None:  # 10 ms of sim time per 10 ms of wall time
        sim_ns[0] += 10_000_000
        clock_pub.publish(Clock(clock=Time(sec=sim_ns[0] // 10**9,
                                           nanosec=sim_ns[0] % 10**9)))

    source.create_timer(0.01, advance)
    assert spun.until(lambda: len(ticks) >= 5)
    steps = [b - a for a, b in itertools.pairwise(ticks)]
    # on sim time (seconds since the first /clock, not since 1970), never early: a tick
    # comes at least 0.1 s of sim time after the last, less one /clock step of slack
    assert 0 < ticks[0] <= ticks[-1] <= sim_ns[0] < 10**12
    assert all(s >= 90_000_000 for s in steps), steps


def test_a_service_answers_a_client(spun: Spun) -> None:
    server = spun.node("server")
    client_node = spun.node("client")
    calls: list[int] = []

    def handle(_request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        calls.append(1)
        response.success, response.message = True, f"call {len(calls)}"
        return response

    server.create_service(Trigger, "runner_test/trigger", handle)
    client = client_node.create_client(Trigger, "runner_test/trigger")
    assert spun.until(client.service_is_ready)
    replies = [client.call_async(Trigger.Request()) for _ in range(3)]
    assert spun.until(lambda: all(f.done() for f in replies))
    assert [f.result().message for f in replies] == ["call 1", "call 2", "call 3"]


def test_a_wakeup_from_another_thread_runs_on_the_executor_thread(
        spun: Spun) -> None:
    node = spun.node("woken")
    runs: list[int] = []
    wake = Wakeup(node, lambda: runs.append(threading.get_ident()))

    def poke() -> None:
        for _ in range(5):
            wake.trigger()
            time.sleep(0.01)

    thread = threading.Thread(target=poke)
    thread.start()
    assert spun.until(lambda: len(runs) >= 1 and not thread.is_alive())
    thread.join()
    assert set(runs) == {threading.get_ident()}


def test_a_wakeup_before_spinning_is_not_lost(spun: Spun) -> None:
    node = spun.node("early", add=False)
    runs: list[int] = []
    wake = Wakeup(node, lambda: runs.append(1))
    assert not wake.trigger()  # no executor yet: kept for the first turn
    spun.executor.add_node(node)
    assert spun.until(lambda: runs == [1], 10.0)


def test_what_the_events_executor_cannot_run_falls_back_to_single(ros_context: Any) -> None:
    plain, guarded, info = (Node(n, context=ros_context) for n in ("plain", "guarded", "info"))
    guarded.create_guard_condition(lambda: None)
    plain.create_subscription(Clock, "/clock", lambda _msg: None, 1)
    info.create_subscription(Clock, "/clock", lambda _msg, _info: None, 1)
    try:
        assert events_incompatibility(plain) == ""
        assert "guard condition" in events_incompatibility(guarded)
        assert "takes the MessageInfo" in events_incompatibility(info)
        assert executor_kind_for([plain], "events") == "events"
        assert executor_kind_for([plain, guarded], "events") == "single"
        assert executor_kind_for([plain, info], "events") == "single"
        assert executor_kind_for([guarded], "multi") == "multi"
    finally:
        for node in (plain, guarded, info):
            node.destroy_node()


def test_spin_returns_when_the_context_shuts_down(ros_context: Any) -> None:
    executor = make_executor("events", ros_context)
    node = Node("spun", context=ros_context)
    executor.add_node(node)
    threading.Timer(0.3, ros_context.try_shutdown).start()
    started = time.monotonic()
    try:
        with contextlib.suppress(ExternalShutdownException):  # as rclpy's spin does
            spin(executor, ros_context, step_s=0.1)
    finally:
        executor.shutdown()
        node.destroy_node()
    assert time.monotonic() - started < 10.0


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_node_process_stops_cleanly_on_a_signal(node_process: Callable[..., Any],
                                                  udp_port: int, sig: int) -> None:
    proc = node_process("mocap_bridge", "-p", f"port:={udp_port}")
    deadline = time.monotonic() + 60
    while "listening" not in proc.output() and time.monotonic() < deadline and proc.alive():
        time.sleep(0.05)
    assert "listening" in proc.output(), proc.output()
    proc.proc.send_signal(sig)
    assert proc.proc.wait(30) == 0, proc.output()
    assert "Traceback" not in proc.output()


def test_fast_timers_report_their_wall_clock_jitter(spun: Spun) -> None:
    from uav_corridor.ros.diagnostics import DiagnosticsPublisher
    from uav_corridor.ros.timing import instrument_timers, jitter_key

    node = spun.node("timed")
    node.diagnostics = DiagnosticsPublisher(node)  # 1 s timer: not fast, not measured
    ticks: list[float] = []
    node.create_timer(0.005, lambda: ticks.append(time.monotonic()))
    assert instrument_timers(node) == 1
    assert instrument_timers(node) == 0  # once only
    assert spun.until(lambda: len(ticks) >= 50)
    window = node.diagnostics.health.windows[jitter_key(0.005)]
    assert len(window) == len(ticks) - 1  # every call after the first, the callback ran too
    report = node.diagnostics.report().values
    assert float(report["timer 5 ms wall jitter_ms p50"]) >= 0.0
    assert "timer 5 ms wall jitter_ms p99" in report


def test_message_info_callbacks_run_on_the_events_executor_once_adapted(
        ros_context: Any) -> None:
    from std_msgs.msg import String

    from uav_corridor.ros.runner import NO_MESSAGE_INFO, adapt_for_events

    executor = make_executor("events", ros_context)
    node = Node("with_info", context=ros_context)
    got: list[tuple[str, Any]] = []
    node.create_subscription(String, "runner_test/info", lambda m, i: got.append((m.data, i)),
                             10)
    pub = node.create_publisher(String, "runner_test/info", 10)
    try:
        assert adapt_for_events(node) == ["/runner_test/info"]
        assert events_incompatibility(node) == ""
        executor.add_node(node)
        assert spin_until(executor, lambda: pub.publish(String(data="x")) or len(got) >= 3,
                          20.0, step_s=0.05)
        assert got[0] == ("x", NO_MESSAGE_INFO)
    finally:
        executor.shutdown()
        node.destroy_node()
