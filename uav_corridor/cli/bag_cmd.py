"""`uav-corridor bag record|play|info`: the bag tools, like `ros2 bag` (which is not installable
here) and on the same files.

`record` and `play` run the bag_recorder / bag_player nodes in this process; `info` only reads.
A damaged bag makes `info` and `play` report what they recovered and exit 1; usage errors and
unreadable inputs are one line and exit 2 (UsageError).
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from uav_corridor.bag.errors import BagError
from uav_corridor.bag.writer import COMPRESSIONS
from uav_corridor.tools.errors import UsageError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="bag_command", metavar="{record,play,info}", required=True)

    info = sub.add_parser("info", help="topics, types, counts, rates, duration, compression")
    info.add_argument("bag", help="bag directory or .mcap file")
    info.set_defaults(_bag=_info)

    rec = sub.add_parser("record", help="record topics to an MCAP bag (Ctrl-C to stop)")
    rec.add_argument("topics", nargs="*", help="topics to record")
    rec.add_argument("-o", "--output", default="",
                     help="bag directory (or FILE.mcap); default rosbag2_<date>-<time>")
    rec.add_argument("-a", "--all", action="store_true", help="record every topic")
    rec.add_argument("-e", "--regex", default="", help="also record topics matching this")
    rec.add_argument("-x", "--exclude", default="", help="never record topics matching this")
    rec.add_argument("--include-hidden", action="store_true", help="also hidden topics")
    rec.add_argument("--compression", choices=sorted(COMPRESSIONS), default="zstd")
    rec.add_argument("--max-bag-size", type=int, default=0, metavar="BYTES",
                     help="split into files of at most this size (0 = no split)")
    rec.add_argument("--max-bag-duration", type=float, default=0.0, metavar="S",
                     help="split into files of at most this duration (0 = no split)")
    rec.set_defaults(_bag=_record)

    play = sub.add_parser("play", help="publish a bag with its timing and /clock")
    play.add_argument("bag", help="bag directory or .mcap file")
    play.add_argument("-r", "--rate", type=float, default=1.0,
                      help="speed factor (0 = as fast as possible)")
    play.add_argument("-l", "--loop", action="store_true", help="play again at the end")
    play.add_argument("--start-offset", type=float, default=0.0, metavar="S",
                      help="skip the first S seconds")
    play.add_argument("--topics", nargs="+", default=[], help="play only these topics")
    play.add_argument("--remap", nargs="+", default=[], metavar="FROM:=TO",
                      help="publish recorded topic FROM on TO")
    play.add_argument("--no-clock", action="store_true", help="do not publish /clock")
    play.add_argument("--clock-period", type=float, default=0.01, metavar="S",
                      help="bag-time period of /clock (default 0.01)")
    play.add_argument("--delay", type=float, default=0.5, metavar="S",
                      help="wait for subscribers before playing (default 0.5)")
    play.add_argument("--reliable", action="store_true",
                      help="offer every topic reliable, so reliable subscribers (RViz's "
                           "default) also get the topics recorded best effort")
    play.set_defaults(_bag=_play)


def run(args: argparse.Namespace) -> int:
    return int(args._bag(args))


def _error(command: str, text: str) -> None:
    print(f"uav-corridor bag {command}: error: {text}", file=sys.stderr)


def _info(args: argparse.Namespace) -> int:
    from uav_corridor.bag.info import format_summary
    from uav_corridor.bag.reader import BagReader

    try:
        summary = BagReader(args.bag).summary()
    except (BagError, OSError) as exc:
        raise UsageError(str(exc)) from None
    print(format_summary(summary))
    if summary.problems:
        _error("info", f"{args.bag} is damaged: recovered {summary.message_count} messages; "
                       + "; ".join(summary.problems))
        return 1
    return 0


def _parameters(values: dict[str, Any]) -> list[Any]:
    from uav_corridor.ros.parameters import parameter_overrides

    return parameter_overrides(values)


def _record(args: argparse.Namespace) -> int:
    from uav_corridor.ros.bag_recorder import BagRecorder
    from uav_corridor.ros.sigint import run_node_owning_sigint

    if not (args.topics or args.all or args.regex):
        raise UsageError("nothing to record: give topics, -a/--all or -e/--regex")
    params = _parameters({
        "output": args.output, "topics": list(args.topics), "all_topics": args.all,
        "regex": args.regex, "exclude_regex": args.exclude,
        "include_hidden": args.include_hidden, "compression": args.compression,
        "max_bag_size_bytes": args.max_bag_size, "max_bag_duration_s": args.max_bag_duration})
    nodes: list[BagRecorder] = []

    def make() -> BagRecorder:
        nodes.append(BagRecorder(parameter_overrides=params))
        return nodes[0]

    code = run_node_owning_sigint(make, ["uav-corridor bag record"])  # see ros/sigint.py
    if nodes:
        nodes[0].recorder.close()  # idempotent: finished unless the interrupt came first
        stats = nodes[0].recorder.stats()
        where = ", ".join(str(f) for f in stats.files) or "nothing (no topic matched)"
        print(f"recorded {stats.written} messages to {where}"
              + (f"; {stats.dropped} dropped" if stats.dropped else ""))
        if nodes[0].recorder.error is not None:
            _error("record", str(nodes[0].recorder.error))
            return 1
    return code


def _play(args: argparse.Namespace) -> int:
    from uav_corridor.ros.bag_player import BagPlayer
    from uav_corridor.ros.sigint import run_node_owning_sigint

    params = _parameters({
        "bag_path": args.bag, "rate": args.rate, "loop": args.loop,
        "start_offset_s": args.start_offset, "topics": list(args.topics),
        "remap": list(args.remap), "publish_clock": not args.no_clock,
        "clock_period_s": args.clock_period, "delay_s": args.delay, "exit_when_done": True,
        "reliability_override": "reliable" if args.reliable else ""})
    nodes: list[BagPlayer] = []

    def make() -> BagPlayer:
        nodes.append(BagPlayer(parameter_overrides=params))
        return nodes[0]

    code = run_node_owning_sigint(make, ["uav-corridor bag play"])  # bad bag/options: 2
    if not nodes:
        return code
    player = nodes[0]
    if player.problems:
        _error("play", f"{args.bag} is damaged: played the {player.published} messages that "
                       "were recovered; " + "; ".join(player.problems))
        return 1
    return 0 if player.completed else 130
