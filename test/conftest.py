"""Test harness: isolated DDS per test run, one rclpy Context per test, node processes.

Every run claims a free ROS_DOMAIN_ID (an flock'ed file per id, so parallel runs on one
machine never share a domain) and limits discovery to this host. Each test that needs ROS
gets its own Context and executor; nothing is left initialised between tests.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from uav_corridor.util.ros_domain import isolate_ros_domain

_DOMAIN_CLAIM = None  # held until the test process exits


def pytest_configure(config: pytest.Config) -> None:
    global _DOMAIN_CLAIM
    _DOMAIN_CLAIM = isolate_ros_domain()
    os.environ.setdefault("RCUTILS_LOGGING_BUFFERED_STREAM", "1")


@pytest.fixture
def ros_context() -> Iterator[object]:
    """A fresh rclpy Context, initialised for this test only."""
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context, domain_id=int(os.environ["ROS_DOMAIN_ID"]))
    try:
        yield context
    finally:
        rclpy.try_shutdown(context=context)


@pytest.fixture
def executor(ros_context: object) -> Iterator[object]:
    """A single-threaded executor on the test's context; nodes added to it are destroyed."""
    from rclpy.executors import SingleThreadedExecutor

    ex = SingleThreadedExecutor(context=ros_context)
    try:
        yield ex
    finally:
        for node in list(ex.get_nodes()):
            ex.remove_node(node)
            node.destroy_node()
        ex.shutdown()


@pytest.fixture
def spin_until(executor: object) -> Callable[..., bool]:
    """`spin_until(predicate, timeout_s)` on the test's executor (monotonic deadline)."""
    from uav_corridor.ros.testing import spin_until as _spin_until

    def _spin(predicate: Callable[[], bool], timeout_s: float = 10.0) -> bool:
        return _spin_until(executor, predicate, timeout_s)

    return _spin


@pytest.fixture
def node_process(tmp_path: Path) -> Iterator[Callable[..., object]]:
    """Start package nodes as OS processes; all are stopped at the end of the test."""
    from uav_corridor.ros.testing import NodeProcess

    started: list[NodeProcess] = []

    def _start(node: str, *ros_args: str, env: dict[str, str] | None = None) -> NodeProcess:
        proc = NodeProcess(node, ros_args, env=env, log_dir=tmp_path)
        started.append(proc)
        return proc

    yield _start
    for proc in started:
        proc.stop()


@pytest.fixture
def udp_port() -> int:
    from uav_corridor.util.net import free_udp_port

    return free_udp_port()


@pytest.fixture
def tcp_port() -> int:
    from uav_corridor.util.net import free_tcp_port

    return free_tcp_port()
