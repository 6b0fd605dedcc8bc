"""Start a graph's nodes as OS processes, watch them, restart by policy, stop them cleanly.

Each node runs as `python -m uav_corridor run <node> --ros-args ...` with one generated
parameter file that merges (in order) the graph's shared files, the node's files and its
inline parameters; output goes to `<log_dir>/<name>.log`.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import yaml

from uav_corridor.graph.spec import GraphSpec, NodeEntry


@dataclass(frozen=True)
class NodeEvent:
    """Something that happened to a node process: 'started', 'exited', 'restarted', 'failed'."""

    kind: str
    name: str
    exit_code: int | None = None
    detail: str = ""


@dataclass
class NodeRun:
    entry: NodeEntry
    log_path: Path
    params_path: Path
    proc: subprocess.Popen | None = None
    restarts: int = 0
    exit_codes: list[int] = field(default_factory=list)
    done: bool = False
    _log: IO[bytes] | None = None


def _merge(base: dict[str, Any], update: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for key, value in update.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = value
    return out


def merged_parameters(entry: NodeEntry, use_sim_time: bool) -> dict[str, Any]:
    """The node's parameters from its files (blocks for this node or for /**) and inline."""
    full_name = f"{entry.namespace.rstrip('/')}/{entry.name}"
    keys = {"/**", entry.executable, entry.name, full_name, full_name.lstrip("/")}
    params: dict[str, Any] = {}
    for path in entry.params_files:
        data = yaml.safe_load(path.read_text()) or {}
        for key, block in data.items():
            if key in keys and isinstance(block, dict):
                params = _merge(params, block.get("ros__parameters") or {})
    params = _merge(params, entry.parameters)
    if use_sim_time:
        params["use_sim_time"] = True
    return params


class GraphRunner:
    """Owns the processes of one running graph."""

    def __init__(self, spec: GraphSpec, log_dir: Path, python: str = sys.executable,
                 environment: dict[str, str] | None = None) -> None:
        self.spec = spec
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.python = python
        self.environment = {**os.environ, **spec.environment, **(environment or {})}
        self.runs = [NodeRun(e, self.log_dir / f"{e.name}.log",
                             self.log_dir / f"{e.name}.params.yaml") for e in spec.nodes]

    def command(self, run: NodeRun) -> list[str]:
        entry = run.entry
        args = [self.python, "-m", "uav_corridor", "run", entry.executable, "--ros-args",
                "-r", f"__node:={entry.name}"]
        if entry.namespace:
            args += ["-r", f"__ns:={entry.namespace}"]
        args += ["--params-file", str(run.params_path)]
        for source, target in entry.remappings.items():
            args += ["-r", f"{source}:={target}"]
        return args

    def _spawn(self, run: NodeRun) -> None:
        params = merged_parameters(run.entry, self.spec.use_sim_time)
        run.params_path.write_text(yaml.safe_dump({"/**": {"ros__parameters": params}},
                                                  sort_keys=False))
        if run._log is None:
            run._log = run.log_path.open("ab")
        run.proc = subprocess.Popen(self.command(run), stdout=run._log,
                                    stderr=subprocess.STDOUT, env=self.environment,
                                    start_new_session=True)

    def start(self) -> list[NodeEvent]:
        events = []
        for run in self.runs:
            self._spawn(run)
            events.append(NodeEvent("started", run.entry.name, detail=f"pid {run.proc.pid}"))
        return events

    def poll(self) -> list[NodeEvent]:
        """Check every process; restart the ones whose policy says so."""
        events = []
        for run in self.runs:
            if run.done or run.proc is None:
                continue
            code = run.proc.poll()
            if code is None:
                continue
            run.exit_codes.append(code)
            events.append(NodeEvent("exited", run.entry.name, code, f"log: {run.log_path}"))
            policy = run.entry.restart
            wants = policy == "always" or (policy == "on-failure" and code != 0)
            if wants and run.restarts < run.entry.max_restarts:
                run.restarts += 1
                self._spawn(run)
                events.append(NodeEvent("restarted", run.entry.name, code,
                                        f"restart {run.restarts}/{run.entry.max_restarts}"))
                continue
            run.done = True
            if run.entry.required:
                events.append(NodeEvent("failed", run.entry.name, code,
                                        f"required node ended (log: {run.log_path})"))
        return events

    def alive(self) -> list[str]:
        return [r.entry.name for r in self.runs if r.proc is not None and r.proc.poll() is None]

    def run_of(self, name: str) -> NodeRun:
        for run in self.runs:
            if run.entry.name == name:
                return run
        raise KeyError(name)

    def kill(self, name: str, sig: int = signal.SIGKILL) -> None:
        """Send a signal to one node (fault injection, tests)."""
        proc = self.run_of(name).proc
        if proc is not None and proc.poll() is None:
            proc.send_signal(sig)

    def stop(self, grace_s: float = 5.0) -> dict[str, int | None]:
        """SIGINT every node (clean rclpy shutdown), then SIGTERM, then SIGKILL."""
        live = [r for r in self.runs if r.proc is not None and r.proc.poll() is None]
        for sig, wait_s in ((signal.SIGINT, grace_s), (signal.SIGTERM, 2.0),
                            (signal.SIGKILL, 2.0)):
            for run in live:
                if run.proc.poll() is None:
                    run.proc.send_signal(sig)
            deadline = time.monotonic() + wait_s
            while time.monotonic() < deadline and any(r.proc.poll() is None for r in live):
                time.sleep(0.05)
            live = [r for r in live if r.proc.poll() is None]
            if not live:
                break
        codes = {}
        for run in self.runs:
            codes[run.entry.name] = None if run.proc is None else run.proc.poll()
            run.done = True
            if run._log is not None:
                run._log.close()
                run._log = None
        return codes


def tail(path: Path, lines: int = 15) -> Iterable[str]:
    """The last lines of a log file (to show why a node died)."""
    try:
        text = path.read_text(errors="replace")
    except OSError:
        return []
    return text.splitlines()[-lines:]
