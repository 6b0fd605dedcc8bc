"""`uav-corridor bench NAME [options]`: benchmarks that print figures (never timed tests).

Each benchmark lives next to the code it measures and provides `add_arguments(parser)` and
`run(args) -> int`; BENCHES maps its name to its module.
"""

from __future__ import annotations

import argparse
import importlib

BENCHES: dict[str, tuple[str, str]] = {}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="bench", metavar="NAME", required=True)
    for name, (module_name, summary) in sorted(BENCHES.items()):
        bench_parser = sub.add_parser(name, help=summary, description=summary)
        module = importlib.import_module(module_name)
        module.add_arguments(bench_parser)
        bench_parser.set_defaults(_bench=module.run)


def run(args: argparse.Namespace) -> int:
    return args._bench(args)
