"""`uav-corridor run NODE [--ros-args ...]`: run one node exactly as `ros2 run` would."""

from __future__ import annotations

import argparse
import importlib

from uav_corridor.cli.main import CliError
from uav_corridor.nodes import UnknownNodeError, find_node


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("node", help="node executable (see `uav-corridor nodes`)")
    parser.add_argument("node_args", nargs=argparse.REMAINDER,
                        help="passed to the node, e.g. --ros-args -p rate:=10 "
                             "--params-file config/x.yaml -r from:=to")


def run(args: argparse.Namespace) -> int:
    try:
        spec = find_node(args.node)
    except UnknownNodeError as exc:
        raise CliError(str(exc)) from None
    if not spec.built:
        raise CliError(f"node '{spec.name}' is planned but not built yet")
    module = importlib.import_module(spec.module)
    return module.main([spec.name, *args.node_args])
