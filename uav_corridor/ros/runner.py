"""Run a node the way `ros2 run` does: init from argv, spin, shut down cleanly."""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence

import rclpy
from rclpy.executors import (
    ExternalShutdownException,
    MultiThreadedExecutor,
    SingleThreadedExecutor,
)
from rclpy.node import Node


def run_node(make_node: Callable[[], Node], args: Sequence[str] | None = None,
             threads: int = 1) -> int:
    """Create the node from `args` (argv with --ros-args ...) and spin it until shutdown.

    Bad ROS arguments or parameter values end the process with one line on stderr and
    exit code 2, never a traceback.
    """
    argv = list(sys.argv if args is None else args)
    name = argv[0] if argv else "node"
    try:
        rclpy.init(args=argv)
    except Exception as exc:  # rclpy raises RCLError subclasses for bad --ros-args
        print(f"{name}: error: invalid ROS arguments: {_one_line(exc)}", file=sys.stderr)
        return 2
    try:
        node = make_node()
    except Exception as exc:  # parameter type/range errors, bad config values
        print(f"{name}: error: {_one_line(exc)}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    executor = MultiThreadedExecutor(threads) if threads > 1 else SingleThreadedExecutor()
    executor.add_node(node)
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0] if text else ''}"
