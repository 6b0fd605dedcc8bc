"""Helpers to spin nodes in-process with a deadline (tests, benchmarks, the demo)."""

from __future__ import annotations

import importlib
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import yaml
from rclpy.executors import Executor
from rclpy.parameter import Parameter

from uav_corridor.nodes import find_node
from uav_corridor.ros.parameters import typed_parameters
from uav_corridor.util.config import flatten
from uav_corridor.util.paths import config_file


def spin_until(executor: Executor, predicate: Callable[[], bool], timeout_s: float,
               step_s: float = 0.01) -> bool:
    """Spin `executor` until `predicate()` is true or the monotonic deadline passes.

    Returns whether the predicate became true; never sleeps blindly.
    """
    deadline = time.monotonic() + timeout_s
    while True:
        if predicate():
            return True
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            return predicate()
        executor.spin_once(timeout_sec=min(step_s, remaining))


def spin_for(executor: Executor, duration_s: float, step_s: float = 0.01) -> None:
    """Spin for a wall-clock duration (to let traffic settle when nothing can be awaited)."""
    spin_until(executor, lambda: False, duration_s, step_s)


def yaml_parameters(path: str | Path, node_name: str,
                    config_cls: type | None = None) -> list[Parameter]:
    """The `<node_name>: ros__parameters:` block of a parameter file as rclpy Parameters,
    typed by `config_cls` when given (needed for empty lists, which YAML leaves untyped)."""
    data = yaml.safe_load(Path(path).read_text()) or {}
    block = data.get(node_name) or data.get(f"/{node_name}") or data.get("/**") or {}
    params = flatten(block.get("ros__parameters", {}))
    if config_cls is not None:
        return typed_parameters(config_cls, params)
    return [Parameter(name, value=value) for name, value in params.items()]


def node_parameters(node_name: str, **overrides: Any) -> list[Parameter]:
    """A package node's parameters from config/<node>.yaml, with overrides (dotted names as
    keyword arguments use `__` for `.`: `stream__latency_s=0.01`)."""
    module = importlib.import_module(find_node(node_name).module)
    values = flatten((yaml.safe_load(config_file(f"{node_name}.yaml").read_text())
                      or {})[node_name]["ros__parameters"])
    values.update({key.replace("__", "."): value for key, value in overrides.items()})
    return typed_parameters(module.CONFIG, values)


class NodeProcess:
    """One node as its own OS process (`python -m uav_corridor run NODE --ros-args ...`).

    Output goes to a log file so a full pipe can never block the node; `stop()` sends
    SIGINT (clean rclpy shutdown) and kills after a grace period.
    """

    def __init__(self, node: str, ros_args: Sequence[str] = (), env: dict[str, str] | None = None,
                 log_dir: str | Path | None = None) -> None:
        self.node = node
        self.log_path = Path(log_dir or tempfile.mkdtemp(prefix="uav_corridor_")) / f"{node}.log"
        cmd = [sys.executable, "-m", "uav_corridor", "run", node]
        if ros_args:
            cmd += ["--ros-args", *ros_args]
        self._log = self.log_path.open("wb")
        self.proc = subprocess.Popen(cmd, stdout=self._log, stderr=subprocess.STDOUT,
                                     env={**os.environ, **(env or {})})

    def alive(self) -> bool:
        return self.proc.poll() is None

    def output(self) -> str:
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text(errors="replace")

    def stop(self, grace_s: float = 5.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(grace_s)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._log.close()
        return self.proc.returncode
