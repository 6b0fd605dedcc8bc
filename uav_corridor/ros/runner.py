"""Run a node the way `ros2 run` does: init from argv, spin, shut down cleanly.

The executor is rclpy's `EventsExecutor` (`rclpy.experimental`): callbacks are dispatched
from rcl's event hooks instead of a wait set rebuilt in Python on every turn, which costs a
third to a half of the CPU per message of `SingleThreadedExecutor` (docs/realtime.md).
`UAV_CORRIDOR_EXECUTOR=single` (or `multi`) in the environment selects rclpy's Python
executors instead (the graph file's `executor:` key sets it per process).

Two behaviours of the installed EventsExecutor (rclpy 7.1, Jazzy) shape `spin`:
- `spin()` and `spin_once()` without a timeout busy-wait (a core at 80 % with nothing to
  do), so the loop here spins for a bounded time (`spin_for`), which sleeps when idle;
- it refuses guard conditions ("Guard conditions not supported"), so a node that has one
  runs on `SingleThreadedExecutor` (`executor_kind_for`); `ros.wakeup.Wakeup` is the way for
  a node's own threads to wake any executor;
- it raises `SystemError: null argument to internal routine` on every message of a
  subscription whose callback takes the MessageInfo, so `adapt_for_events` gives such a
  callback the message and an empty MessageInfo instead (no publication sequence numbers:
  vanishing_point_node's `dropped` count stays 0 on this executor).
"""

from __future__ import annotations

import functools
import os
import signal
import sys
import threading
from collections.abc import Callable, Iterable, Sequence
from typing import Any

import rclpy
from rclpy.context import Context
from rclpy.executors import (
    Executor,
    ExternalShutdownException,
    MultiThreadedExecutor,
    SingleThreadedExecutor,
)
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.subscription import Subscription
from rclpy.task import Future

from uav_corridor.ros.timing import instrument_timers

#: environment variable choosing the executor: one of EXECUTORS
EXECUTOR_ENV = "UAV_CORRIDOR_EXECUTOR"
EXECUTORS = ("events", "single", "multi")
DEFAULT_EXECUTOR = "events"
#: longest sleep of one spin turn: how soon a shutdown is noticed when nothing else happens
SPIN_STEP_S = 0.5


class ExecutorChoiceError(ValueError):
    """An unknown executor name in UAV_CORRIDOR_EXECUTOR."""


def executor_kind(environ: dict[str, str] | None = None) -> str:
    """The executor named by UAV_CORRIDOR_EXECUTOR (default `events`)."""
    value = (environ if environ is not None else os.environ).get(EXECUTOR_ENV, "")
    kind = value.strip().lower() or DEFAULT_EXECUTOR
    if kind not in EXECUTORS:
        raise ExecutorChoiceError(f"{EXECUTOR_ENV}={value!r}: one of {', '.join(EXECUTORS)}")
    return kind


def executor_kind_for(nodes: Iterable[Node], wanted: str) -> str:
    """`wanted`, unless it is `events` and a node needs what the installed EventsExecutor
    cannot do (`events_incompatibility`): then `single`."""
    if wanted == "events" and any(events_incompatibility(node) for node in nodes):
        return "single"
    return wanted


def events_incompatibility(node: Node) -> str:
    """Why the node cannot run on the installed EventsExecutor ("" if it can): it refuses
    guard conditions, and a subscription whose callback takes the MessageInfo makes it
    raise `SystemError: null argument to internal routine` on every message (unless
    `adapt_for_events` changed it)."""
    if next(iter(node.guards), None) is not None:  # `guards` is a generator
        return "it has a guard condition"
    for sub in node.subscriptions:
        if sub._callback_type is Subscription.CallbackType.WithMessageInfo:
            return f"its subscription to {sub.topic_name} takes the MessageInfo"
    return ""


#: what an adapted MessageInfo callback gets: no timestamps, no sequence numbers
NO_MESSAGE_INFO: dict = {}


def adapt_for_events(node: Node) -> list[str]:
    """Make the node's MessageInfo callbacks plain ones that get NO_MESSAGE_INFO (the
    EventsExecutor fails on them); the topics changed. Subscriptions made later are not."""
    changed = []
    for sub in node.subscriptions:
        if sub._callback_type is Subscription.CallbackType.WithMessageInfo:
            sub.callback = functools.partial(_without_info, sub.callback)
            sub._callback_type = Subscription.CallbackType.MessageOnly
            changed.append(sub.topic_name)
    return changed


def _without_info(callback: Callable[[Any, Any], None], msg: Any) -> None:
    callback(msg, NO_MESSAGE_INFO)


def make_executor(kind: str, context: Context | None = None, threads: int = 2) -> Executor:
    """A new executor of `kind` (EXECUTORS) on `context`."""
    if kind == "events":
        return EventsExecutor(context=context)
    if kind == "multi":
        return MultiThreadedExecutor(max(threads, 2), context=context)
    if kind == "single":
        return SingleThreadedExecutor(context=context)
    raise ExecutorChoiceError(f"unknown executor {kind!r}: one of {', '.join(EXECUTORS)}")


def spin_for(executor: Executor, duration_s: float, until: Future | None = None) -> None:
    """Run callbacks for `duration_s` (or until `until` is done), sleeping when idle.

    `spin_until_future_complete` with a timeout lets the EventsExecutor run every callback
    that comes in that time in one call (a fifth less CPU per message than a `spin_once` per
    callback, measured at 2000 messages/s); a fresh future each time, since every call adds
    a done-callback to it."""
    executor.spin_until_future_complete(until if until is not None else Future(),
                                        timeout_sec=duration_s)


def quiet_sigint() -> None:
    """Let SIGINT only shut rclpy down (its handler does), not also raise KeyboardInterrupt
    in whatever callback runs then: the spin loop ends with ExternalShutdownException and
    the nodes are destroyed cleanly, with no traceback in the log. Call before rclpy.init,
    from the main thread (elsewhere it does nothing)."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, _ignore_signal)


def _ignore_signal(_signum: int, _frame: object) -> None:
    """Python's part of SIGINT: nothing (rclpy's own handler shuts the context down)."""


def spin(executor: Executor, context: Context, step_s: float = SPIN_STEP_S) -> None:
    """Spin until the context shuts down (a SIGINT raises KeyboardInterrupt, a SIGTERM
    ExternalShutdownException, as rclpy's own spin does); every executor kind sleeps
    between events (see the module docstring)."""
    while context.ok():
        try:
            spin_for(executor, step_s)
        except (KeyboardInterrupt, ExternalShutdownException):
            raise
        except Exception:
            if context.ok():
                raise
            return  # a callback cut short by the shutdown (publishing on a dead context)


def run_node(make_node: Callable[[], Node], args: Sequence[str] | None = None,
             threads: int = 1) -> int:
    """Create the node from `args` (argv with --ros-args ...) and spin it until shutdown.

    Bad ROS arguments, parameter values or executor names end the process with one line on
    stderr and exit code 2, never a traceback. `threads` > 1 asks for rclpy's
    MultiThreadedExecutor.
    """
    argv = list(sys.argv if args is None else args)
    name = argv[0] if argv else "node"
    try:
        wanted = "multi" if threads > 1 else executor_kind()
    except ExecutorChoiceError as exc:
        print(f"{name}: error: {exc}", file=sys.stderr)
        return 2
    quiet_sigint()
    try:
        rclpy.init(args=argv)
    except Exception as exc:  # rclpy raises RCLError subclasses for bad --ros-args
        print(f"{name}: error: invalid ROS arguments: {_one_line(exc)}", file=sys.stderr)
        return 2
    context = rclpy.get_default_context()
    node = executor = None
    try:
        try:
            node = make_node()
        except (KeyboardInterrupt, ExternalShutdownException):
            return 0  # stopped while starting: as clean as a stop while spinning
        except Exception as exc:  # parameter type/range errors, bad config values
            print(f"{name}: error: {_one_line(exc)}", file=sys.stderr)
            return 2
        instrument_timers(node)
        if wanted == "events":
            adapt_for_events(node)
        kind = executor_kind_for([node], wanted)
        if kind != wanted:
            node.get_logger().info(f"{kind} executor, not {wanted}: "
                                   f"{events_incompatibility(node)}")
        executor = make_executor(kind, context, threads)
        executor.add_node(node)
        spin(executor, context)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if executor is not None:
            executor.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0] if text else ''}"
