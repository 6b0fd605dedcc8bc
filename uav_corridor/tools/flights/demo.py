"""The demo flight (`uav-corridor demo`): the closed-loop corridor mission, then its report.

`fly_demo(options, out_dir)` starts config/graphs/corridor_flight.yaml as `mission.demo`
adapts it (every node its own process, use_sim_time), supervises the flight
(`tools.flights.supervisor`) and writes out_dir/: the MCAP bag, report.md, report.html,
report.json, the plots and annotated camera frames. It prints the verdict and returns the
exit code: 0 when the mission completed and every criterion passed, 1 otherwise.
"""

from __future__ import annotations

import sys
from pathlib import Path

from uav_corridor.common.corridor import CorridorGeometry
from uav_corridor.graph.spec import GraphFileError, load_graph
from uav_corridor.mission.demo import VEHICLES, DemoOptions, corridor_of, demo_graph
from uav_corridor.tools.errors import UsageError
from uav_corridor.tools.flights.supervisor import FlightEnd, Supervisor, print_status
from uav_corridor.util.paths import config_dir

GRAPH = "corridor_flight"
#: the camera's position in the body frame, where the report evaluates the vision's truth
CAMERA_OFFSET_M = (0.05, 0.0, 0.0)


def fly_demo(options: DemoOptions, out_dir: Path, quiet: bool = False,
             foxglove: bool = False) -> int:
    try:
        base = load_graph(config_dir() / "graphs" / f"{GRAPH}.yaml", config_dir())
        spec = demo_graph(base, options, out_dir)
    except (GraphFileError, ValueError, OSError) as exc:
        raise UsageError(str(exc)) from None
    if foxglove:  # foxglove_bridge joins the graph (ros/foxglove_graph.py)
        from uav_corridor.ros.foxglove_graph import how_to_connect, with_foxglove_bridge

        spec, port = with_foxglove_bridge(spec, free_ports=options.free_ports,
                                          corridor_length_m=options.corridor_length_m)
        print(f"demo: {how_to_connect(port)}", flush=True)
    corridor = corridor_of(base, options.corridor_length_m)
    print(f"demo: {options.vehicle} ({options.platform or VEHICLES[options.vehicle][1]}), "
          f"radio {options.radio}, corridor {corridor.length_m:g} m at {options.speed_m_s:g} "
          f"m/s; output in {out_dir}", flush=True)
    supervisor = Supervisor(spec, out_dir / "logs", corridor, wall_limit_s=options.duration_s,
                            status=None if quiet else print_status, interruptible=True)
    end = supervisor.run()
    if end.failure:
        print(f"\ndemo: {end.failure}", file=sys.stderr)
        for line in end.failed_log:
            print(f"    {line}", file=sys.stderr)
    if end.interrupted:
        print("\ndemo: interrupted; writing the report of what was flown")
    return write_demo_report(out_dir, corridor, end, options)


def write_demo_report(out_dir: Path, corridor: CorridorGeometry, end: FlightEnd,
                      options: DemoOptions) -> int:
    from uav_corridor.mission.frames import annotated_frames
    from uav_corridor.mission.metrics import compute_metrics, verdict_criteria
    from uav_corridor.mission.report import write_report
    from uav_corridor.ros.flightlog import read_flight

    bags = sorted(out_dir.glob("flight*/*.mcap")) + sorted(out_dir.glob("flight*.mcap"))
    if not bags:
        print(f"demo: no bag was recorded in {out_dir}; no report", file=sys.stderr)
        return 1
    bag = bags[0].parent if bags[0].parent.name.startswith("flight") else bags[0]
    flight = read_flight(bag, corridor, camera_offset_m=CAMERA_OFFSET_M)
    metrics = compute_metrics(flight.log, truth_orientation=flight.truth_orientation)
    frames = annotated_frames(flight.log, flight.images, count=4)
    notes = [f"vehicle {options.vehicle}, radio {options.radio}, corridor speed "
             f"{options.speed_m_s:g} m/s, wall time {end.wall_s:.0f} s, final mission phase: "
             f"{end.phase or 'none'}"]
    if end.failure:
        notes.append(f"failure: {end.failure}")
    files = write_report(flight.log, metrics, out_dir, frames,
                         title=f"Corridor flight {out_dir.name}", notes=notes,
                         truth_orientation=flight.truth_orientation)
    criteria = verdict_criteria(metrics)
    complete = end.mission_done and all(c.passed for c in criteria)
    print(f"demo: report {files.markdown} (and {files.html.name}, {len(files.plots)} plots)")
    for c in criteria:
        print(f"  {'pass' if c.passed else 'FAIL'}  {c.name}: {c.value:.4g}"
              f"{(' ' + c.unit) if c.unit else ''} (limit {c.limit:g})")
    if complete:
        print("demo: mission complete")
        return 0
    reasons = [c.name for c in criteria if not c.passed]
    if not end.phase.startswith("done"):
        reasons.insert(0, f"mission ended in phase {end.phase or 'none'!r}")
    if end.failure:
        reasons.insert(0, end.failure)
    print(f"demo: mission FAILED: {'; '.join(reasons)}")
    return 1
