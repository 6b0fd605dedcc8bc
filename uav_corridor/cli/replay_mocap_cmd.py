"""`uav-corridor replay-mocap CSV`: play recorded Vicon poses as a live Vicon UDP stream.

Feeds mocap_bridge (and through it velocity_observer) with a real flight:

    uav-corridor replay-mocap ../shared/data/mocap/euroc_V2_03_difficult/vicon0/data.csv
"""

from __future__ import annotations

import argparse
import math

from uav_corridor.tools.errors import UsageError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("csv", help="EuRoC vicon0/data.csv (ns, position m, quaternion w first)")
    parser.add_argument("--host", default="127.0.0.1", help="where mocap_bridge listens")
    parser.add_argument("--port", type=int, default=51001, help="its UDP port (51001)")
    parser.add_argument("--object", default="uav", help="Vicon object name (topic "
                                                        "/mocap/<object>/pose); default uav")
    parser.add_argument("--speed", type=float, default=1.0,
                        help="playback speed factor (2 = twice as fast); default 1")
    parser.add_argument("--start", type=float, default=0.0, metavar="S",
                        help="skip the first S seconds of the recording")
    parser.add_argument("--duration", type=float, default=math.inf, metavar="S",
                        help="play only S seconds of the recording")
    parser.add_argument("--loop", action="store_true", help="play again and again (Ctrl-C stops)")
    parser.add_argument("--pad", type=int, default=0, metavar="BYTES",
                        help="pad datagrams with zeros to this size, as Tracker does (1024)")


def run(args: argparse.Namespace) -> int:
    from uav_corridor.estimation.euroc import EurocFormatError, load_vicon
    from uav_corridor.protocols.vicon import ViconPacketError
    from uav_corridor.tools.replay_mocap import ReplayConfig, ViconReplayer

    if not 1 <= args.port <= 65535:
        raise UsageError(f"--port {args.port} is not a UDP port")
    try:
        series = load_vicon(args.csv).slice_s(args.start, args.duration)
        config = ReplayConfig(object_name=args.object, speed=args.speed, loop=args.loop,
                              pad_to=args.pad)
        replayer = ViconReplayer(series, args.host, args.port, config)
    except (EurocFormatError, ValueError) as exc:
        raise UsageError(str(exc)) from None
    print(f"replaying {len(series)} poses ({series.t_s[-1] - series.t_s[0]:.1f} s) of "
          f"'{args.object}' to {args.host}:{args.port} at {args.speed:g}x", flush=True)
    try:
        stats = replayer.run()
    except KeyboardInterrupt:
        replayer.stop.set()
        raise
    except (OSError, ViconPacketError) as exc:
        raise UsageError(f"cannot send to {args.host}:{args.port}: {exc}") from None
    print(f"sent {stats.sent} datagrams in {stats.duration_s:.1f} s ({stats.loops} loops); "
          f"send lateness p50 {stats.late_p50_ms:.2f} ms, p99 {stats.late_p99_ms:.2f} ms")
    return 0
