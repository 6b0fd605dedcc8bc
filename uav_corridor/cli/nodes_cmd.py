"""`uav-corridor nodes`: the node executables, one line each."""

from __future__ import annotations

import argparse

from uav_corridor.nodes import NODES


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--names", action="store_true", help="print the names only")


def run(args: argparse.Namespace) -> int:
    width = max(len(spec.name) for spec in NODES)
    for spec in NODES:
        if args.names:
            print(spec.name)
        else:
            print(f"{spec.name:<{width}}  {spec.summary}")
    return 0
