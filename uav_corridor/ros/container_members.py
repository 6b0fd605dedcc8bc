"""A container's members: what the container knows of each node it holds (`Member`), the
events it reports about them (`ContainerEvent`), how a member's node is built with only its
own arguments, and which member a callback's exception belongs to (`Departed` remembers the
destroyed ones, whose late callbacks are ignored). The container itself (executor, shared
clock, restart policy applied) is `ros.container`."""

from __future__ import annotations

import contextlib
import json
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from rclpy.context import Context
from rclpy.exceptions import InvalidHandle
from rclpy.node import Node

from uav_corridor.graph.container_file import MemberSpec
from uav_corridor.nodes import find_node
from uav_corridor.ros.timing import instrument_timers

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


def event_writer(fd: int | None) -> Callable[[ContainerEvent], None]:
    """A report function writing each event as one JSON line to `fd` (none: dropped)."""
    def write(event: ContainerEvent) -> None:
        if fd is None:
            return
        with contextlib.suppress(OSError):  # nobody listens any more: the log has it
            os.write(fd, (event.to_json() + "\n").encode())
    return write


@dataclass
class Member:
    spec: MemberSpec
    node: Node | None = None
    restarts: int = 0
    exit_codes: list[int] = field(default_factory=list)
    done: bool = False
    last_error: str = ""
    rebuilding: bool = False  # a restart is being built

    def status(self) -> str:
        """One line for the container's /diagnostics."""
        state = "running" if self.node is not None else ("ended" if self.done
                                                         else "restarting")
        return f"{state}, {self.restarts} restarts" + (
            f", last error: {self.last_error}" if self.last_error else "")

    def failed(self) -> bool:
        """A required member that ended for good with a non-zero code."""
        return (self.done and bool(self.exit_codes) and self.exit_codes[-1] != 0
                and self.spec.required)


def build_node(spec: MemberSpec, context: Context) -> Node:
    """A new instance of a member's node, with only its own arguments (any thread)."""
    node_cls = find_node(spec.executable).load().NODE
    node = node_cls(context=context, use_global_arguments=False,
                    cli_args=["--ros-args", *spec.ros_args])
    instrument_timers(node)
    return node


class Departed:
    """Destroyed members' nodes, kept a while: the EventsExecutor may still run a callback of
    one that it had queued before the removal (that raises InvalidHandle: ignored)."""

    def __init__(self, keep_s: float = DEPARTED_KEEP_S) -> None:
        self._keep_s = keep_s
        self._nodes: list[tuple[Node, float]] = []

    def add(self, node: Node) -> None:
        self._nodes.append((node, time.monotonic()))

    def owns(self, exc: BaseException, live: dict[int, str]) -> bool:
        """Whether the exception is a late callback of a destroyed member: raised in its
        code, or an InvalidHandle the executor met taking a message for it (no frame of a
        live member, `live` as for `innermost_owner`, then)."""
        now = time.monotonic()
        self._nodes = [(n, t) for n, t in self._nodes if now - t < self._keep_s]
        if not self._nodes:
            return False
        if innermost_owner(exc, {id(n): "" for n, _ in self._nodes}) is not None:
            return True
        return isinstance(exc, InvalidHandle) and innermost_owner(exc, live) is None


def innermost_owner(exc: BaseException, by_id: dict[int, str]) -> str | None:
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


def one_line(exc: BaseException) -> str:
    """`Type: first line of the message`."""
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0] if text else ''}"
