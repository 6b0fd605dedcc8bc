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

What the container knows of each member, its events and how a member is built:
`ros.container_members`.
"""

from __future__ import annotations

import argparse
import os
import sys
import threading
import traceback
from collections.abc import Callable
from typing import Any

import rclpy
from rclpy.context import Context
from rclpy.executors import Executor, ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.task import Future
from rclpy.time_source import TimeSource

from uav_corridor.graph.container_file import ContainerFile, read_container_file
from uav_corridor.graph.spec import GraphFileError
from uav_corridor.ros.container_members import (
    CALLBACK_RAISED,
    CONSTRUCTION_FAILED,
    ContainerEvent,
    Departed,
    Member,
    build_node,
    event_writer,
    innermost_owner,
    one_line,
)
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
from uav_corridor.util.health import Level

__all__ = ["Container", "ContainerEvent", "main"]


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
        self._departed = Departed()  # destroyed members (their late callbacks are ignored)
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

    def _construct(self, member: Member) -> bool:
        """Build a member here and now (while starting)."""
        try:
            node = build_node(member.spec, self.context)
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
        member.last_error = one_line(exc)
        self._ended(member, CONSTRUCTION_FAILED, member.last_error)

    def _rebuild(self, member: Member, exit_code: int) -> None:
        """A restart, in a thread of its own: building a node takes a while (parameters,
        sockets, imports) and the other members keep running meanwhile; it joins the
        executor from the executor's thread."""
        node, error = None, None
        try:
            node = build_node(member.spec, self.context)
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
        if self._departed.owns(exc, self._live_by_id()):
            return  # a late callback of a node already destroyed
        name = self._culprit(exc)
        text = "".join(traceback.format_exception(exc)).rstrip()
        logger = self.node.get_logger() if self.node is not None else None
        if name is None:
            if logger is not None:
                logger.error(f"a callback raised and no node of the container owns it:\n{text}")
            raise exc
        member = self.members[name]
        member.last_error = one_line(exc)
        if logger is not None:
            logger.error(f"node {name} raised out of a callback:\n{text}")
        self._destroy(member)
        self._ended(member, CALLBACK_RAISED, member.last_error)

    def _live_by_id(self) -> dict[int, str]:
        return {id(m.node): name for name, m in self.members.items() if m.node is not None}

    def _culprit(self, exc: BaseException) -> str | None:
        """The member whose code raised: the innermost frame of the traceback that runs a
        method of a member node (or of an object holding one as `_node`)."""
        return innermost_owner(exc, self._live_by_id())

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
        self._departed.add(node)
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
            values[name] = m.status()
        down = [n for n, m in self.members.items() if m.node is None]
        if down:
            return Level.WARN, f"not running: {', '.join(down)}", values
        return Level.OK, f"{len(self.members)} nodes running", values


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
    container = Container(spec, context, event_writer(args.events_fd), kind)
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
    return 1 if any(m.failed() for m in container.members.values()) else 0


if __name__ == "__main__":
    sys.exit(main())
