"""A component container: several of the package's nodes in one process, on one rclpy
context (one DDS participant), one executor and, with `share_clock`, one /clock
subscription, as rclcpp's component containers do.

`python -m uav_corridor.ros.container FILE [--events-fd N] [--control-fd M]` loads the
nodes FILE lists (`graph.container_file`; `uav-corridor up` writes it for a graph's
`container:` entries). Each node gets only its own ROS arguments (name, namespace,
parameter file, remappings), exactly what it would get as its own process, so every node
stays runnable alone. A node that raises out of a callback (or fails to construct) is
reported, destroyed and restarted by its own policy (`restart`, `max_restarts`) while the
other nodes run on; `--events-fd` receives one JSON line per event (started, exited,
restarted, failed) for the graph runner, and `--control-fd` takes `kill NAME [CODE]`
lines (a node killed in its container: the fault flights' node kills). /diagnostics carries
the container's own status. SIGINT / SIGTERM destroy every node cleanly.

Shared clock: a node normally subscribes /clock itself under use_sim_time; in a container
the container's own node does it once and sets every member's clock (each member's
TimeSource is detached from /clock after construction), so a /clock message costs one
callback per process instead of one per node.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
import threading
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import rclpy
from rclpy.context import Context
from rclpy.exceptions import InvalidHandle
from rclpy.executors import Executor, ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.task import Future
from rclpy.time_source import TimeSource

from uav_corridor.graph.container_file import ContainerFile, MemberSpec, read_container_file
from uav_corridor.graph.spec import GraphFileError
from uav_corridor.nodes import find_node
from uav_corridor.ros.diagnostics import DiagnosticsPublisher
from uav_corridor.ros.runner import (
    SPIN_STEP_S,
    ExecutorChoiceError,
    adapt_for_events,
    events_incompatibility,
    executor_kind,
    executor_kind_for,
    make_executor,
    quiet_sigint,
    spin_for,
)
from uav_corridor.ros.timing import instrument_timers
from uav_corridor.util.health import Level

#: exit codes reported for a node: bad construction (as run_node), an exception in a callback
CONSTRUCTION_FAILED = 2
CALLBACK_RAISED = 1
#: how long a destroyed member's late callbacks are recognised (and ignored)
DEPARTED_KEEP_S = 10.0


@dataclass(frozen=True)
class ContainerEvent:
    kind: str  # started, exited, restarted, failed
    name: str
    exit_code: int | None = None
    detail: str = ""

    def to_json(self) -> str:
        return json.dumps({"kind": self.kind, "name": self.name, "exit_code": self.exit_code,
                           "detail": self.detail})


@dataclass
class Member:
    spec: MemberSpec
    node: Node | None = None
    restarts: int = 0
    exit_codes: list[int] = field(default_factory=list)
    done: bool = False
    last_error: str = ""
    rebuilding: bool = False  # a restart is being built


class Container:
    """Loads the members, spins them on one executor, restarts the ones that crash."""

    def __init__(self, spec: ContainerFile, context: Context,
                 report: Callable[[ContainerEvent], None] | None = None,
                 executor: str = "events") -> None:
        self.spec = spec
        self.context = context
        self._report = report or (lambda _event: None)
        self._wanted = executor
        self.members = {m.name: Member(m) for m in spec.members}
        self.node: Node | None = None  # the container's own node (diagnostics, /clock)
        self.time_source: TimeSource | None = None
        self.executor: Executor | None = None
        self.executor_kind = ""
        self._stopping = False
        # destroyed members, kept a while: the EventsExecutor may still run a callback of one
        # that it had queued before the removal (that raises InvalidHandle: ignored)
        self._departed: list[tuple[Node, float]] = []
        self._turn = Future()  # done when the container must stop

    # --- loading -----------------------------------------------------------------------------
    def start(self) -> None:
        self.node = Node(self.spec.name, context=self.context, use_global_arguments=False)
        self.diagnostics = DiagnosticsPublisher(self.node, status=self._status)
        for member in self.members.values():
            self._construct(member)
        sim_time = any(self._uses_sim_time(m.node) for m in self.members.values() if m.node)
        if sim_time and self.spec.share_clock:  # its TimeSource subscribes /clock for all
            self.node.set_parameters([Parameter("use_sim_time", value=True)])
            self.time_source = self.node._time_source
        live = [m.node for m in self.members.values() if m.node is not None]
        if self._wanted == "events":
            for node in live:
                adapt_for_events(node)
        self.executor_kind = executor_kind_for([*live, self.node], self._wanted)
        if self.executor_kind != self._wanted:
            self.node.get_logger().warning(
                f"{self._wanted} executor asked for, {self.executor_kind} used: " + "; ".join(
                    f"{n.get_name()}: {events_incompatibility(n)}" for n in live
                    if events_incompatibility(n)))
        self.executor = make_executor(self.executor_kind, self.context)
        self.executor.add_node(self.node)
        for member in self.members.values():
            if member.node is not None:
                self._attach(member)
        self.node.get_logger().info(
            f"container {self.spec.name}: {len(live)} of {len(self.members)} nodes on one "
            f"{self.executor_kind} executor" + (", one /clock subscription"
                                                 if self.time_source else ""))

    def _build(self, spec: MemberSpec) -> Node:
        """A new instance of a member's node, with only its own arguments (any thread)."""
        node_cls = find_node(spec.executable).load().NODE
        node = node_cls(context=self.context, use_global_arguments=False,
                        cli_args=["--ros-args", *spec.ros_args])
        instrument_timers(node)
        return node

    def _construct(self, member: Member) -> bool:
        """Build a member here and now (while starting)."""
        try:
            node = self._build(member.spec)
        except Exception as exc:  # unknown node, bad parameters, ports in use, ...
            self._build_failed(member, exc)
            return False
        self._built(member, node)
        return True

    def _built(self, member: Member, node: Node) -> None:
        member.node = node
        self._emit("started", member.spec.name, detail=f"in container {self.spec.name} "
                                                       f"(pid {os.getpid()})")
        if self.executor is not None:
            self._attach(member)

    def _build_failed(self, member: Member, exc: BaseException) -> None:
        member.node = None
        member.last_error = _one_line(exc)
        self._ended(member, CONSTRUCTION_FAILED, member.last_error)

    def _rebuild(self, member: Member, exit_code: int) -> None:
        """A restart, in a thread of its own: building a node takes a while (parameters,
        sockets, imports) and the other members keep running meanwhile; it joins the
        executor from the executor's thread."""
        node, error = None, None
        try:
            node = self._build(member.spec)
        except Exception as exc:
            error = exc

        def join() -> None:
            member.rebuilding = False
            if self._stopping or not self.context.ok() or self.executor is None:
                if node is not None:
                    node.destroy_node()
                return
            if error is not None:
                self._build_failed(member, error)
                return
            assert node is not None
            self._built(member, node)
            self._emit("restarted", member.spec.name, exit_code,
                       f"restart {member.restarts}/{member.spec.max_restarts}")

        self.call_soon(join)

    @staticmethod
    def _uses_sim_time(node: Node) -> bool:
        return bool(node.get_parameter("use_sim_time").value)

    def _attach(self, member: Member) -> None:
        """Add a constructed member to the executor (and to the shared clock)."""
        node = member.node
        assert node is not None and self.executor is not None
        if self.executor_kind == "events":
            adapt_for_events(node)
        why = events_incompatibility(node) if self.executor_kind == "events" else ""
        if why:  # a restarted node that changed its ways: this executor cannot run it
            self._destroy(member)
            self._ended(member, CONSTRUCTION_FAILED, f"{why}, which the EventsExecutor "
                        "cannot run (run it alone, or UAV_CORRIDOR_EXECUTOR=single)")
            return
        if self.time_source is not None and self._uses_sim_time(node):
            node._time_source.detach_node()  # its own /clock subscription goes
            self.time_source.attach_clock(node.get_clock())
        self.executor.add_node(node)

    # --- running -----------------------------------------------------------------------------
    def spin(self) -> None:
        """Spin until shutdown, a stop request or no member left; a callback that raises
        ends only its own node."""
        while self.context.ok() and not self._stopping and (
                self.alive() or any(m.rebuilding for m in self.members.values())):
            self.spin_once(SPIN_STEP_S)

    def spin_once(self, timeout_s: float) -> None:
        """Callbacks for `timeout_s` (less if `stop` comes); an exception out of a member's
        callback ends that member (reported, restarted by its policy), not the container."""
        assert self.executor is not None
        self._turn = Future()  # a fresh one: every turn adds a done-callback to it
        try:
            spin_for(self.executor, timeout_s, self._turn)
        except (KeyboardInterrupt, ExternalShutdownException):
            raise
        except Exception as exc:
            self._on_exception(exc)

    def alive(self) -> list[str]:
        return [name for name, m in self.members.items() if m.node is not None]

    def stop(self) -> None:
        """Ask the spin loop to end (from the executor's thread)."""
        self._stopping = True
        if not self._turn.done():
            self._turn.set_result(True)  # ends the turn in progress

    def call_soon(self, fn: Callable[[], Any]) -> None:
        """Run `fn` on the executor's thread (thread-safe)."""
        if self.executor is not None:
            self.executor.create_task(fn)

    def kill(self, name: str, exit_code: int = -9) -> bool:
        """End a member as a kill would (destroyed now), then apply its restart policy."""
        member = self.members.get(name)
        if member is None or member.node is None:
            return False
        self._destroy(member)
        self._ended(member, exit_code, "killed")
        return True

    def _on_exception(self, exc: BaseException) -> None:
        if not self.context.ok():  # a callback cut short by the shutdown: not a crash
            self._stopping = True
            return
        if self._from_departed(exc):
            return  # a late callback of a node already destroyed
        name = self._culprit(exc)
        text = "".join(traceback.format_exception(exc)).rstrip()
        logger = self.node.get_logger() if self.node is not None else None
        if name is None:
            if logger is not None:
                logger.error(f"a callback raised and no node of the container owns it:\n{text}")
            raise exc
        member = self.members[name]
        member.last_error = _one_line(exc)
        if logger is not None:
            logger.error(f"node {name} raised out of a callback:\n{text}")
        self._destroy(member)
        self._ended(member, CALLBACK_RAISED, member.last_error)

    def _culprit(self, exc: BaseException) -> str | None:
        """The member whose code raised: the innermost frame of the traceback that runs a
        method of a member node (or of an object holding one as `_node`)."""
        by_id = {id(m.node): name for name, m in self.members.items() if m.node is not None}
        return _innermost_owner(exc, by_id)

    def _from_departed(self, exc: BaseException) -> bool:
        """Whether the exception is a late callback of a destroyed member: raised in its
        code, or an InvalidHandle the executor met taking a message for it (no frame of
        ours then)."""
        now = time.monotonic()
        self._departed = [(n, t) for n, t in self._departed if now - t < DEPARTED_KEEP_S]
        if not self._departed:
            return False
        if _innermost_owner(exc, {id(n): "" for n, _ in self._departed}) is not None:
            return True
        return isinstance(exc, InvalidHandle) and self._culprit(exc) is None

    def _ended(self, member: Member, exit_code: int, detail: str) -> None:
        member.exit_codes.append(exit_code)
        name = member.spec.name
        self._emit("exited", name, exit_code, detail)
        if member.spec.wants_restart(exit_code, member.restarts):
            member.restarts += 1
            if self.executor is None:  # still starting: build it again here
                if self._construct(member):
                    self._emit("restarted", name, exit_code,
                               f"restart {member.restarts}/{member.spec.max_restarts}")
            else:
                member.rebuilding = True
                threading.Thread(target=self._rebuild, args=(member, exit_code),
                                 name=f"restart-{name}", daemon=True).start()
            return
        member.done = True
        if member.spec.required:
            self._emit("failed", name, exit_code, f"required node ended ({detail})")

    def _destroy(self, member: Member) -> None:
        node, member.node = member.node, None
        if node is None:
            return
        if self.time_source is not None:
            self.time_source._associated_clocks.discard(node.get_clock())
        if self.executor is not None:
            self.executor.remove_node(node)
        self._departed.append((node, time.monotonic()))
        try:
            node.destroy_node()
        except Exception as exc:  # a half-broken node: it goes anyway
            if self.node is not None:
                self.node.get_logger().warn(f"destroying {member.spec.name}: {exc!r}")

    def shutdown(self) -> None:
        """Destroy every member, then the container's node and the executor."""
        for member in self.members.values():
            self._destroy(member)
        if self.executor is not None:
            self.executor.shutdown()
            self.executor = None
        if self.node is not None:
            self.node.destroy_node()
            self.node = None

    def _emit(self, kind: str, name: str, exit_code: int | None = None,
              detail: str = "") -> None:
        event = ContainerEvent(kind, name, exit_code, detail)
        if self.node is not None:
            text = f"{name}: {kind}" + (f" (code {exit_code})" if exit_code is not None
                                        else "") + (f": {detail}" if detail else "")
            if kind in ("started", "restarted"):  # rclpy wants one severity per call site
                self.node.get_logger().info(text)
            else:
                self.node.get_logger().warning(text)
        self._report(event)

    def _status(self, _now_s: float) -> tuple[Level, str, dict[str, str]]:
        values = {"executor": self.executor_kind, "shared clock": str(self.time_source is not
                                                                      None)}
        for name, m in self.members.items():
            state = "running" if m.node is not None else ("ended" if m.done else "restarting")
            values[f"{name}"] = f"{state}, {m.restarts} restarts" + (
                f", last error: {m.last_error}" if m.last_error else "")
        down = [n for n, m in self.members.items() if m.node is None]
        if down:
            return Level.WARN, f"not running: {', '.join(down)}", values
        return Level.OK, f"{len(self.members)} nodes running", values


def _innermost_owner(exc: BaseException, by_id: dict[int, str]) -> str | None:
    """by_id[id(obj)] of the innermost traceback frame running a method of such an obj (or
    of an object holding one as `_node`), None if no frame does."""
    found = None
    tb = exc.__traceback__
    while tb is not None:
        owner = tb.tb_frame.f_locals.get("self")
        for candidate in (owner, getattr(owner, "_node", None)):
            if candidate is not None and id(candidate) in by_id:
                found = by_id[id(candidate)]
                break
        tb = tb.tb_next
    return found


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0] if text else ''}"


def _event_writer(fd: int | None) -> Callable[[ContainerEvent], None]:
    def write(event: ContainerEvent) -> None:
        if fd is None:
            return
        with contextlib.suppress(OSError):  # nobody listens any more: the log has it
            os.write(fd, (event.to_json() + "\n").encode())
    return write


def _read_control(fd: int, container: Container) -> None:
    """`kill NAME [CODE]` lines; end of file (the graph runner went away) stops the
    container."""
    with os.fdopen(fd, "r", encoding="utf-8", errors="replace") as stream:
        for line in stream:
            words = line.split()
            if len(words) >= 2 and words[0] == "kill":
                code = int(words[2]) if len(words) > 2 and words[2].lstrip("-").isdigit() \
                    else -9
                container.call_soon(lambda n=words[1], c=code: container.kill(n, c))
    container.call_soon(container.stop)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m uav_corridor.ros.container",
                                     description="run several nodes in one process")
    parser.add_argument("file", help="container file (uav_corridor.graph.container_file)")
    parser.add_argument("--events-fd", type=int, default=None)
    parser.add_argument("--control-fd", type=int, default=None)
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    try:
        spec = read_container_file(args.file)
        kind = executor_kind()
    except (GraphFileError, ExecutorChoiceError) as exc:
        print(f"container: error: {exc}", file=sys.stderr)
        return 2
    quiet_sigint()
    rclpy.init(args=[f"container_{spec.name}"])
    context = rclpy.get_default_context()
    container = Container(spec, context, _event_writer(args.events_fd), kind)
    try:
        container.start()
        if args.control_fd is not None:
            threading.Thread(target=_read_control, args=(args.control_fd, container),
                             name="container-control", daemon=True).start()
        container.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        container.shutdown()
        rclpy.try_shutdown()
    failed = any(m.done and m.exit_codes and m.exit_codes[-1] != 0 and m.spec.required
                 for m in container.members.values())
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
