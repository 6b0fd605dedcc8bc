"""`uav-corridor up GRAPH`: start a graph file's nodes until Ctrl-C or until a required node
dies (reported with its exit code; exit code 1). A node is its own process, or runs with
others in the process of the container its entry names (`container:`); `--no-containers`
starts every node as its own process."""

from __future__ import annotations

import argparse
import signal
import sys
import time
from pathlib import Path

from uav_corridor.graph.runner import GraphRunner, NodeEvent, tail
from uav_corridor.graph.spec import GraphFileError, load_graph
from uav_corridor.tools.errors import UsageError
from uav_corridor.util.paths import config_dir


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("graph", help="graph file, or the name of one in config/graphs/")
    parser.add_argument("--log-dir", type=Path, default=None,
                        help="where node logs go (default: out/<graph>-<timestamp>/logs)")
    parser.add_argument("--duration", type=float, default=0.0,
                        help="stop after this many seconds (0 = until Ctrl-C)")
    parser.add_argument("--no-containers", action="store_true",
                        help="every node its own process, whatever containers the file names")


def resolve_graph_path(text: str) -> Path:
    path = Path(text)
    if path.is_file():
        return path
    for candidate in (config_dir() / "graphs" / text, config_dir() / "graphs" / f"{text}.yaml"):
        if candidate.is_file():
            return candidate
    raise UsageError(f"graph file not found: {text}")


def report(event: NodeEvent) -> None:
    code = "" if event.exit_code is None else f" (exit code {event.exit_code})"
    print(f"[up] {event.name}: {event.kind}{code} {event.detail}".rstrip(), flush=True)


def run(args: argparse.Namespace) -> int:
    try:
        spec = load_graph(resolve_graph_path(args.graph), config_dir())
    except GraphFileError as exc:
        raise UsageError(str(exc)) from None
    if args.no_containers:
        spec = spec.without_containers()
    log_dir = args.log_dir or Path("out") / f"{spec.name}-{time.strftime('%Y%m%d-%H%M%S')}" / \
        "logs"
    runner = GraphRunner(spec, log_dir)
    stopping = False

    def _stop(signum: int, _frame: object) -> None:
        nonlocal stopping
        stopping = True

    signal.signal(signal.SIGINT, _stop)
    signal.signal(signal.SIGTERM, _stop)
    for event in runner.start():
        report(event)
    deadline = time.monotonic() + args.duration if args.duration > 0 else None
    failed = None
    while not stopping and failed is None:
        for event in runner.poll():
            report(event)
            if event.kind == "failed":
                failed = event
                for line in tail(runner.run_of(event.name).log_path):
                    print(f"    {line}", file=sys.stderr)
        if deadline is not None and time.monotonic() >= deadline:
            break
        time.sleep(0.1)
    codes = runner.stop()
    print(f"[up] stopped {spec.name}: " + ", ".join(f"{n}={c}" for n, c in codes.items()))
    return 1 if failed else 0
