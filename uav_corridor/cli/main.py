"""`uav-corridor`: the project's command line (also `python -m uav_corridor` and `./run ...`).

Subcommands are registered in COMMANDS by module path and imported only when used, so that
`--help` and `nodes` stay fast. A command module provides `add_arguments(parser)` and
`run(args) -> int` (the exit code).
"""

from __future__ import annotations

import argparse
import importlib
import sys
from dataclasses import dataclass

from uav_corridor.tools.errors import UsageError


@dataclass(frozen=True)
class Command:
    name: str
    module: str
    summary: str


COMMANDS: tuple[Command, ...] = (
    Command("nodes", "uav_corridor.cli.nodes_cmd", "list the node executables"),
    Command("run", "uav_corridor.cli.run_cmd", "run one node like `ros2 run` (--ros-args ...)"),
    Command("demo", "uav_corridor.cli.demo_cmd",
            "fly the closed-loop corridor mission in the simulator and write a flight report"),
    Command("faults", "uav_corridor.cli.faults_cmd",
            "fly fault scenarios (mocap, camera, radio, node kills) and check their outcomes"),
    Command("up", "uav_corridor.cli.up_cmd",
            "start a graph file's nodes, each its own process (like ros2 launch)"),
    Command("params", "uav_corridor.cli.params_cmd",
            "a node's parameters with descriptions (--write regenerates its config YAML)"),
    Command("bench", "uav_corridor.cli.bench_cmd", "benchmarks that print figures"),
    Command("estimate", "uav_corridor.cli.vision_cmd",
            "corridor rotation and offsets of images or a bag's image topic"),
    Command("validate", "uav_corridor.cli.vision_cmd",
            "vision accuracy: synthetic sweeps (markdown, plots) or York Urban scores"),
    Command("bag", "uav_corridor.cli.bag_cmd",
            "record, play and inspect MCAP bags (like ros2 bag)"),
    Command("replay-mocap", "uav_corridor.cli.replay_mocap_cmd",
            "play recorded Vicon poses (EuRoC CSV) as a live Vicon UDP stream"),
    Command("replay-estimate", "uav_corridor.cli.replay_estimate_cmd",
            "replay a flight's bag through the vision nodes and the observer, compare"),
    Command("suite-under-load", "uav_corridor.cli.suite_under_load_cmd",
            "run the test suite on fresh clones while CPU-bound burners compete"),
)


def _command_name(argv: list[str]) -> str | None:
    for token in argv:
        if not token.startswith("-"):
            return token
        if token in ("-h", "--help", "--version"):
            return None
    return None


def build_parser(selected: str | None) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="uav-corridor",
        description="Corridor flight for a small multirotor: ROS 2 nodes, tools and benchmarks.",
    )
    from uav_corridor import __version__

    parser.add_argument("--version", action="version", version=f"uav-corridor {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for command in COMMANDS:
        cmd_parser = sub.add_parser(command.name, help=command.summary,
                                    description=command.summary)
        if command.name == selected:
            module = importlib.import_module(command.module)
            module.add_arguments(cmd_parser)
            cmd_parser.set_defaults(_run=module.run)
    return parser


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    parser = build_parser(_command_name(argv))
    args = parser.parse_args(argv)
    try:
        code = args._run(args)
    except UsageError as exc:
        print(f"uav-corridor {args.command}: error: {exc}", file=sys.stderr)
        code = 2
    except KeyboardInterrupt:
        code = 130
    sys.exit(code)
