"""Ctrl-C left to rclpy alone, for the nodes whose shutdown writes something (a bag, a server
to stop).

rclpy's SIGINT handler shuts the context down (spin returns and `run_node` destroys the node)
and then calls Python's own handler, whose KeyboardInterrupt comes at the main thread's next
bytecode: during the node's cleanup, or after run_node returned, even at interpreter exit.
The process then ended with status 130 or -2 after a clean shutdown (seen in `bag record`
and foxglove_bridge tests under load). With Python's handler a no-op while the node runs,
rclpy's shutdown is the only effect of Ctrl-C. `runner.run_node` has the same race for every
node (reported to the lead; this wraps it for this module's callers only).
"""

from __future__ import annotations

import signal
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager, suppress

import rclpy
from rclpy.node import Node

from uav_corridor.ros.runner import run_node


@contextmanager
def rclpy_owns_sigint() -> Iterator[None]:
    previous = signal.signal(signal.SIGINT, lambda *_: None)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


class _StartupInterrupted(BaseException):
    """Ctrl-C while run_node was still starting the node (not an Exception: run_node's own
    handlers must let it through)."""


def run_node_owning_sigint(make_node: Callable[[], Node], args: Sequence[str] | None = None
                           ) -> int:
    """`run_node` with Ctrl-C left to rclpy. A Ctrl-C during start-up (the context shut down
    while the node or the executor was being made: rcl then refuses to create them) ends the
    process cleanly too, after the node, if it was made, is destroyed (a bag finished)."""
    made: list[Node] = []

    def make() -> Node:
        try:
            made.append(make_node())
        except Exception:
            if rclpy.ok():
                raise
            raise _StartupInterrupted from None
        return made[-1]

    with rclpy_owns_sigint():
        try:
            return run_node(make, args)
        except (_StartupInterrupted, Exception):
            if rclpy.ok():
                raise
        for node in made:
            with suppress(Exception):  # rcl refuses some of it once shut down
                node.destroy_node()
        return 0
