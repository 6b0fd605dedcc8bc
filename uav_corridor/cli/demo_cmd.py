"""`uav-corridor demo` (`./run demo`): fly the closed-loop corridor mission and report it.

The options and the output directory; the flight itself is `tools.flights.demo.fly_demo`:
config/graphs/corridor_flight.yaml, a live status line while the mission node flies arm ->
takeoff -> hover -> corridor -> hover -> land, then out/<timestamp>/ with the MCAP bag,
report.md, report.html, the plots and annotated camera frames, and the verdict. Exit code 0
when the mission completed and every criterion passed, 1 otherwise.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from uav_corridor.mission.demo import VEHICLES, DemoOptions
from uav_corridor.tools.errors import UsageError
from uav_corridor.util.ros_domain import isolate_ros_domain


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--vehicle", choices=sorted(VEHICLES), default="quad_plus",
                        help="airframe: the seed's quadrotor in + or x, or the hexacopter")
    parser.add_argument("--platform", default="",
                        help="platform preset (config/platforms); default: the vehicle's")
    parser.add_argument("--radio", choices=("dsm2", "mavlink"), default="dsm2",
                        help="radio link from the ground station to the vehicle")
    parser.add_argument("--speed", type=float, default=0.4, metavar="M_S",
                        help="speed along the corridor [m/s]")
    parser.add_argument("--headless-fast", action="store_true",
                        help="real_time_factor 0: the sim runs as fast as the ground station "
                             "keeps up (lockstep)")
    parser.add_argument("--duration", type=float, default=230.0, metavar="S",
                        help="wall-clock limit of the flight [s]")
    parser.add_argument("--corridor-length", type=float, default=0.0, metavar="M",
                        help="corridor length [m] (default: config/corridor.yaml's)")
    parser.add_argument("--hover", type=float, default=4.0, metavar="S",
                        help="hover time before and after the corridor [s]")
    parser.add_argument("--camera-rate", type=float, default=0.0, metavar="HZ",
                        help="camera frame rate [Hz] (default: the sim's, 30)")
    parser.add_argument("--free-ports", action="store_true",
                        help="pick free ports for every link and a free ROS_DOMAIN_ID "
                             "(parallel runs, tests)")
    parser.add_argument("--out", type=Path, default=Path("out"),
                        help="parent directory of the run's output directory")
    parser.add_argument("--quiet", action="store_true", help="no live status line")
    parser.add_argument("--mocap-everywhere", action="store_true",
                        help="the old all-mocap flight: the Vicon covers the corridor too, "
                             "the controller flies the centre line (default: mocap in the "
                             "room only, the corridor on the camera alone, there and back)")
    parser.add_argument("--foxglove", action="store_true",
                        help="also run foxglove_bridge: watch the flight live in Foxglove "
                             "(ws://127.0.0.1:8765, layout config/foxglove/corridor_demo.json)")


def run(args: argparse.Namespace) -> int:
    from uav_corridor.tools.flights.demo import fly_demo

    if args.speed <= 0 or args.duration <= 0:
        raise UsageError("--speed and --duration must be positive")
    options = DemoOptions(args.vehicle, args.platform, args.radio, args.speed,
                          args.headless_fast, args.duration, args.corridor_length, args.hover,
                          args.free_ports, args.camera_rate,
                          vision_only=not args.mocap_everywhere)
    if args.free_ports:  # and a DDS domain of its own: graphs side by side stay apart
        claim = isolate_ros_domain()
        print(f"demo: ROS_DOMAIN_ID {claim.domain_id} (--free-ports)")
    out_dir = (args.out / time.strftime("%Y%m%d-%H%M%S")).resolve()
    out_dir.mkdir(parents=True, exist_ok=True)
    return fly_demo(options, out_dir, quiet=args.quiet, foxglove=args.foxglove)
