"""`uav-corridor bench NAME [options]`: benchmarks that print figures (never timed tests).

Each benchmark lives next to the code it measures and provides `add_arguments(parser)` and
`run(args) -> int`; BENCHES maps its name to its module.
"""

from __future__ import annotations

import argparse
import importlib

BENCHES: dict[str, tuple[str, str]] = {
    "estimation": ("uav_corridor.tools.bench.estimation",
                   "mocap datagram -> odometry: processing, end-to-end latency, accuracy"),
    "graph": ("uav_corridor.tools.bench.graph",
              "vision graph as 3 processes: image stamp -> pose latency at 30/60 Hz"),
    "control": ("uav_corridor.tools.bench.control",
                "controller tick, 200 Hz timer jitter, odometry -> radio frame latency"),
    "bag": ("uav_corridor.tools.bench.bag",
            "record 30 Hz images + 100 Hz poses, replay timing at rate 1, rate-0 replay speed"),
    "sim": ("uav_corridor.tools.bench.sim",
            "physics and simulator step times, real-time factor with/without the camera"),
    "vision": ("uav_corridor.tools.bench.vision",
               "corridor vision per frame vs line detection alone (320x240, 640x480)"),
    "fuzz": ("uav_corridor.tools.bench.fuzz",
             "every parser of outside data under N fuzz cases: counts, failures, slowest"),
    "station": ("uav_corridor.tools.bench.station",
                "the demo graph flown per process / EventsExecutor / composed: CPU per node, "
                "Vicon -> radio latency, controller jitter, camera rate, failsafes"),
    "soak": ("uav_corridor.tools.flights.soak",
             "10 min (sim) of corridor passes: memory growth, queues, rates, bag complete"),
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="bench", metavar="NAME", required=True)
    for name, (module_name, summary) in sorted(BENCHES.items()):
        bench_parser = sub.add_parser(name, help=summary, description=summary)
        module = importlib.import_module(module_name)
        module.add_arguments(bench_parser)
        bench_parser.set_defaults(_bench=module.run)


def run(args: argparse.Namespace) -> int:
    return args._bench(args)
