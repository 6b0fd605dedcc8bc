"""Start a graph's processes, watch them, restart by policy, stop them cleanly.

A node that is not in a container runs as `python -m uav_corridor run <node> --ros-args ...`
with one generated parameter file that merges (in order) the graph's shared files, the
node's files and its inline parameters; output goes to `<log_dir>/<name>.log`. The nodes of
a container run together as `python -m uav_corridor.ros.container <log_dir>/<name>.container
.yaml` (each with its own generated parameter file and arguments); the container reports its
nodes' events (started, exited, restarted, failed) over a pipe, which `poll()` turns into
NodeEvents named after the node, and takes node kills over another pipe. A container
process that ends is restarted by the container's own policy.
"""

from __future__ import annotations

import contextlib
import json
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

from uav_corridor.graph.container_file import ContainerFile, MemberSpec, write_container_file
from uav_corridor.graph.spec import ContainerEntry, GraphSpec, NodeEntry

#: the module a container process runs (`python -m ...`)
CONTAINER_MODULE = "uav_corridor.ros.container"
#: the executable name of a container's NodeRun.entry
CONTAINER_EXECUTABLE = "container"


@dataclass(frozen=True)
class NodeEvent:
    """Something that happened to a node or a container: 'started', 'exited', 'restarted',
    'failed'."""

    kind: str
    name: str
    exit_code: int | None = None
    detail: str = ""


@dataclass
class NodeRun:
    """One OS process: a node, or a container (then `entry` stands for the container and
    `members` are its nodes)."""

    entry: NodeEntry
    log_path: Path
    params_path: Path
    proc: subprocess.Popen | None = None
    restarts: int = 0
    exit_codes: list[int] = field(default_factory=list)
    done: bool = False
    members: tuple[NodeEntry, ...] = ()
    members_alive: set[str] = field(default_factory=set)
    _log: IO[bytes] | None = None
    _events: int | None = None  # read end of the container's event pipe
    _control: int | None = None  # write end of its control pipe
    _pending: bytes = b""

    @property
    def name(self) -> str:
        return self.entry.name

    @property
    def is_container(self) -> bool:
        return bool(self.members)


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
    if use_sim_time and "use_sim_time" not in entry.parameters:  # a node's own choice wins
        params["use_sim_time"] = True
    return params


def container_entry(container: ContainerEntry, members: tuple[NodeEntry, ...]) -> NodeEntry:
    """The stand-in NodeEntry of a container's process (its name and restart policy)."""
    return NodeEntry(CONTAINER_EXECUTABLE, container.name, restart=container.restart,
                     max_restarts=container.max_restarts,
                     required=any(m.required for m in members))


class GraphRunner:
    """Owns the processes of one running graph."""

    def __init__(self, spec: GraphSpec, log_dir: Path, python: str = sys.executable,
                 environment: dict[str, str] | None = None) -> None:
        self.spec = spec
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.python = python
        self.environment = {**os.environ, **spec.environment, **(environment or {})}
        self.runs: list[NodeRun] = []
        seen: set[str] = set()
        for entry in spec.nodes:
            if not entry.container:
                self.runs.append(NodeRun(entry, self.log_dir / f"{entry.name}.log",
                                         self.log_dir / f"{entry.name}.params.yaml"))
            elif entry.container not in seen:
                seen.add(entry.container)
                members = spec.container_members(entry.container)
                settings = spec.containers.get(entry.container,
                                               ContainerEntry(entry.container))
                self.runs.append(NodeRun(
                    container_entry(settings, members),
                    self.log_dir / f"{entry.container}.log",
                    self.log_dir / f"{entry.container}.container.yaml", members=members))

    def node_args(self, entry: NodeEntry) -> list[str]:
        """A node's ROS arguments (after --ros-args): name, namespace, parameters, remaps."""
        args = ["-r", f"__node:={entry.name}"]
        if entry.namespace:
            args += ["-r", f"__ns:={entry.namespace}"]
        args += ["--params-file", str(self.log_dir / f"{entry.name}.params.yaml")]
        for source, target in entry.remappings.items():
            args += ["-r", f"{source}:={target}"]
        return args

    def command(self, run: NodeRun) -> list[str]:
        if run.is_container:
            return [self.python, "-m", CONTAINER_MODULE, str(run.params_path)]
        return [self.python, "-m", "uav_corridor", "run", run.entry.executable, "--ros-args",
                *self.node_args(run.entry)]

    def _write_params(self, entry: NodeEntry) -> None:
        params = merged_parameters(entry, self.spec.use_sim_time)
        (self.log_dir / f"{entry.name}.params.yaml").write_text(
            yaml.safe_dump({"/**": {"ros__parameters": params}}, sort_keys=False))

    def _spawn(self, run: NodeRun) -> None:
        for entry in run.members or (run.entry,):
            self._write_params(entry)
        if run._log is None:
            run._log = run.log_path.open("ab")
        command, pass_fds = self.command(run), ()
        child_ends: list[int] = []
        if run.is_container:
            settings = self.spec.containers.get(run.name, ContainerEntry(run.name))
            write_container_file(run.params_path, ContainerFile(run.name, tuple(
                MemberSpec(m.executable, m.name, tuple(self.node_args(m)), m.restart,
                           m.max_restarts, m.required) for m in run.members),
                settings.share_clock))
            self._close_pipes(run)
            events_r, events_w = os.pipe()
            control_r, control_w = os.pipe()
            os.set_blocking(events_r, False)
            run._events, run._control, run._pending = events_r, control_w, b""
            child_ends = [events_w, control_r]
            command += ["--events-fd", str(events_w), "--control-fd", str(control_r)]
            pass_fds = tuple(child_ends)
        try:
            run.proc = subprocess.Popen(command, stdout=run._log, stderr=subprocess.STDOUT,
                                        env=self.environment, start_new_session=True,
                                        pass_fds=pass_fds)
        finally:
            for fd in child_ends:
                os.close(fd)
        run.members_alive = set()

    def start(self) -> list[NodeEvent]:
        events = []
        for run in self.runs:
            self._spawn(run)
            what = f" ({', '.join(m.name for m in run.members)})" if run.is_container else ""
            events.append(NodeEvent("started", run.name, detail=f"pid {run.proc.pid}{what}"))
        return events

    def poll(self) -> list[NodeEvent]:
        """Check every process (and every container's reports); restart by policy."""
        events = []
        for run in self.runs:
            if run.is_container:
                events += self._container_events(run)
            if run.done or run.proc is None:
                continue
            code = run.proc.poll()
            if code is None:
                continue
            events += self._container_events(run)  # what it said before it ended
            run.members_alive = set()
            run.exit_codes.append(code)
            events.append(NodeEvent("exited", run.name, code, f"log: {run.log_path}"))
            policy = run.entry.restart
            wants = policy == "always" or (policy == "on-failure" and code != 0)
            if wants and run.restarts < run.entry.max_restarts:
                run.restarts += 1
                self._spawn(run)
                events.append(NodeEvent("restarted", run.name, code,
                                        f"restart {run.restarts}/{run.entry.max_restarts}"))
                continue
            run.done = True
            self._close_pipes(run)
            if run.entry.required:
                events.append(NodeEvent("failed", run.name, code,
                                        f"required node ended (log: {run.log_path})"))
        return events

    def _container_events(self, run: NodeRun) -> list[NodeEvent]:
        if run._events is None:
            return []
        try:
            while chunk := os.read(run._events, 65536):
                run._pending += chunk
        except BlockingIOError:
            pass
        except OSError:
            return []
        lines = run._pending.split(b"\n")
        run._pending = lines.pop()
        events = []
        for line in lines:
            try:
                data = json.loads(line)
                event = NodeEvent(str(data["kind"]), str(data["name"]), data.get("exit_code"),
                                  str(data.get("detail", "")))
            except (ValueError, KeyError, TypeError):
                continue  # not one of its reports
            if event.kind in ("started", "restarted"):
                run.members_alive.add(event.name)
            elif event.kind == "exited":
                run.members_alive.discard(event.name)
            if event.kind in ("exited", "failed"):
                event = NodeEvent(event.kind, event.name, event.exit_code,
                                  f"{event.detail} (container {run.name}, log: "
                                  f"{run.log_path})")
            events.append(event)
        return events

    def alive(self) -> list[str]:
        """Names of the live processes and of the live nodes of live containers."""
        names = []
        for run in self.runs:
            if run.proc is not None and run.proc.poll() is None:
                names.append(run.name)
                names += sorted(run.members_alive)
        return names

    def run_of(self, name: str) -> NodeRun:
        """The process of a node (its container's for a node in one) or of a container."""
        for run in self.runs:
            if run.name == name or any(m.name == name for m in run.members):
                return run
        raise KeyError(name)

    def kill(self, name: str, sig: int = signal.SIGKILL) -> None:
        """Send a signal to one node's process (fault injection, tests). A node in a
        container is killed inside it (destroyed at once, then restarted by its policy); a
        container's name signals the whole container."""
        run = self.run_of(name)
        if run.proc is None or run.proc.poll() is not None:
            return
        if run.is_container and name != run.name:
            if run._control is not None:
                with contextlib.suppress(OSError):  # it just ended: poll() will say
                    os.write(run._control, f"kill {name} {-int(sig)}\n".encode())
            return
        run.proc.send_signal(sig)

    def stop(self, grace_s: float = 5.0) -> dict[str, int | None]:
        """SIGINT every process (clean rclpy shutdown), then SIGTERM, then SIGKILL. The
        exit code of a container is given for it and for each of its nodes."""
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
            code = None if run.proc is None else run.proc.poll()
            codes[run.name] = code
            for member in run.members:
                codes[member.name] = code
            run.done = True
            self._close_pipes(run)
            if run._log is not None:
                run._log.close()
                run._log = None
        return codes

    @staticmethod
    def _close_pipes(run: NodeRun) -> None:
        for fd in (run._events, run._control):
            if fd is not None:
                with contextlib.suppress(OSError):
                    os.close(fd)
        run._events = run._control = None


def tail(path: Path, lines: int = 15) -> Iterable[str]:
    """The last lines of a log file (to show why a node died)."""
    try:
        text = path.read_text(errors="replace")
    except OSError:
        return []
    return text.splitlines()[-lines:]
