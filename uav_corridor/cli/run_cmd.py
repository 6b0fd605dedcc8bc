"""`uav-corridor run NODE [--ros-args ...]`: run one node exactly as `ros2 run` would."""

from __future__ import annotations

import argparse

from uav_corridor.nodes import UnknownNodeError, find_node
from uav_corridor.tools.errors import UsageError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("node", help="node executable (see `uav-corridor nodes`)")
    parser.add_argument("node_args", nargs=argparse.REMAINDER,
                        help="passed to the node, e.g. --ros-args -p rate:=10 "
                             "--params-file config/x.yaml -r from:=to")


def run(args: argparse.Namespace) -> int:
    try:
        spec = find_node(args.node)
    except UnknownNodeError as exc:
        raise UsageError(str(exc)) from None
    return spec.load().main([spec.name, *args.node_args])
