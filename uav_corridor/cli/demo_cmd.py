"""`uav-corridor demo` (`./run demo`): fly the closed-loop corridor mission and report it.

Starts config/graphs/corridor_flight.yaml (every node its own process, use_sim_time), shows
a live status line while the mission node flies arm -> takeoff -> hover -> corridor ->
hover -> land, then writes out/<timestamp>/ with the MCAP bag, report.md, report.html, the
plots and annotated camera frames, and prints the verdict. Exit code 0 when the mission
completed and every criterion passed, 1 otherwise.
"""

from __future__ import annotations

import argparse
import signal
import sys
import time
from pathlib import Path

from uav_corridor.mission.demo import VEHICLES, DemoOptions, corridor_of, demo_graph
from uav_corridor.tools.errors import UsageError
from uav_corridor.util.paths import config_dir

GRAPH = "corridor_flight"
#: how long to wait for the nodes to come up and the mission to start, wall clock
STARTUP_S = 90.0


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
                        help="pick free ports for every link (parallel runs, tests)")
    parser.add_argument("--out", type=Path, default=Path("out"),
                        help="parent directory of the run's output directory")
    parser.add_argument("--quiet", action="store_true", help="no live status line")


def run(args: argparse.Namespace) -> int:
    from uav_corridor.graph.runner import GraphRunner, tail
    from uav_corridor.graph.spec import GraphFileError, load_graph

    if args.speed <= 0 or args.duration <= 0:
        raise UsageError("--speed and --duration must be positive")
    options = DemoOptions(args.vehicle, args.platform, args.radio, args.speed,
                          args.headless_fast, args.duration, args.corridor_length, args.hover,
                          args.free_ports, args.camera_rate)
    out_dir = (args.out / time.strftime("%Y%m%d-%H%M%S")).resolve()
    out_dir.mkdir(parents=True, exist_ok=True)
    try:
        base = load_graph(config_dir() / "graphs" / f"{GRAPH}.yaml", config_dir())
        spec = demo_graph(base, options, out_dir)
    except (GraphFileError, ValueError, OSError) as exc:
        raise UsageError(str(exc)) from None
    corridor = corridor_of(base, options.corridor_length_m)
    print(f"demo: {args.vehicle} ({options.platform or VEHICLES[args.vehicle][1]}), radio "
          f"{args.radio}, corridor {corridor.length_m:g} m at {args.speed:g} m/s; output in "
          f"{out_dir}", flush=True)

    runner = GraphRunner(spec, out_dir / "logs")
    interrupted = False

    def _stop(_signum: int, _frame: object) -> None:
        nonlocal interrupted
        interrupted = True

    previous = {s: signal.signal(s, _stop) for s in (signal.SIGINT, signal.SIGTERM)}
    verdict_phase, failure = "", ""
    started = time.monotonic()
    try:
        runner.start()
        verdict_phase, failure = _watch(runner, corridor, options, started, args.quiet,
                                        lambda: interrupted)
    finally:
        codes = runner.stop()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    wall_s = time.monotonic() - started
    if failure:
        print(f"\ndemo: {failure}", file=sys.stderr)
        name = failure.split(" ", 1)[0]
        if name in codes:
            for line in tail(runner.run_of(name).log_path):
                print(f"    {line}", file=sys.stderr)
    if interrupted:
        print("\ndemo: interrupted; writing the report of what was flown")
    return _report(out_dir, corridor, verdict_phase, failure, wall_s, args)


def _watch(runner: object, corridor: object, options: DemoOptions, started: float,
           quiet: bool, interrupted: object) -> tuple[str, str]:
    """Spin a monitor until the mission ends, a node dies or time runs out."""
    from uav_corridor.ros.watch import watching

    last_print = 0.0
    failure = ""
    with watching(corridor) as watch:
        monitor = watch.monitor
        try:
            while not interrupted():
                watch.spin_once(0.05)
                for event in runner.poll():
                    if event.kind == "failed":
                        failure = f"{event.name} exited with code {event.exit_code}"
                if failure:
                    break
                phase = monitor.phase
                if phase.startswith(("done", "failed")):
                    break
                elapsed = time.monotonic() - started
                if elapsed > options.duration_s:
                    failure = (f"time limit of {options.duration_s:g} s reached in phase "
                               f"{phase!r}")
                    break
                if not phase.strip() and elapsed > STARTUP_S:
                    failure = "the mission did not start (no mission/phase)"
                    break
                if not quiet and time.monotonic() - last_print > 0.5:
                    last_print = time.monotonic()
                    print("\r" + monitor.status_line()[:160].ljust(160), end="", flush=True)
            return monitor.phase, failure
        finally:
            if not quiet:
                print()


def _report(out_dir: Path, corridor: object, phase: str, failure: str, wall_s: float,
            args: argparse.Namespace) -> int:
    from uav_corridor.mission.frames import annotated_frames
    from uav_corridor.mission.metrics import compute_metrics, verdict_criteria
    from uav_corridor.mission.report import write_report
    from uav_corridor.ros.flightlog import read_flight

    bags = sorted(out_dir.glob("flight*/*.mcap")) + sorted(out_dir.glob("flight*.mcap"))
    if not bags:
        print(f"demo: no bag was recorded in {out_dir}; no report", file=sys.stderr)
        return 1
    bag = bags[0].parent if bags[0].parent.name.startswith("flight") else bags[0]
    flight = read_flight(bag, corridor, camera_offset_m=(0.05, 0.0, 0.0))
    metrics = compute_metrics(flight.log, truth_orientation=flight.truth_orientation)
    frames = annotated_frames(flight.log, flight.images, count=4)
    notes = [f"vehicle {args.vehicle}, radio {args.radio}, corridor speed {args.speed:g} m/s, "
             f"wall time {wall_s:.0f} s, final mission phase: {phase or 'none'}"]
    if failure:
        notes.append(f"failure: {failure}")
    files = write_report(flight.log, metrics, out_dir, frames,
                         title=f"Corridor flight {out_dir.name}", notes=notes)
    criteria = verdict_criteria(metrics)
    complete = phase.startswith("done") and not failure and all(c.passed for c in criteria)
    print(f"demo: report {files.markdown} (and {files.html.name}, {len(files.plots)} plots)")
    for c in criteria:
        print(f"  {'pass' if c.passed else 'FAIL'}  {c.name}: {c.value:.4g}"
              f"{(' ' + c.unit) if c.unit else ''} (limit {c.limit:g})")
    if complete:
        print("demo: mission complete")
        return 0
    reasons = [c.name for c in criteria if not c.passed]
    if not phase.startswith("done"):
        reasons.insert(0, f"mission ended in phase {phase or 'none'!r}")
    if failure:
        reasons.insert(0, failure)
    print(f"demo: mission FAILED: {'; '.join(reasons)}")
    return 1
