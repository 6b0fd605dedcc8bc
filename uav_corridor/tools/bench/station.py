"""`uav-corridor bench station`: the ground station's CPU, latency and timing, flying the demo.

The demo graph (`mission.demo.demo_graph`: camera 30 Hz, mocap 100 Hz, control 200 Hz,
everything recorded; free-running, lockstep off, unless --lockstep) is flown for a fixed
sim time in each configuration, one after the other, in one run:

- `processes-single`: every node its own process on rclpy's SingleThreadedExecutor (as the
  graph ran before issue 16);
- `processes-events`: every node its own process on the EventsExecutor;
- `composed`: the graph file's containers (one process, one executor, one /clock
  subscription each) on the EventsExecutor.

For each, over the measured window (after --warmup-s of sim time):
- CPU per process (node or container; user + system, children included: the sim's renderer)
  in CPU seconds per flight second (psutil), and the ground station's total (all but
  sim_node); the watching process (this one) apart;
- Vicon datagram in -> radio frame out (MAVLink) on the wire, median and p99
  (`tools.bench.station_wire`);
- the controller's 200 Hz timer: wall-clock period jitter, p99 over each 5 s (the node's
  /diagnostics, `ros.timing`), the median and the worst of those windows;
- the camera rate delivered (camera_node's published rate) and the vision's rate, the
  odometry rate at the controller, the real-time factor (Vicon frames per wall second) and
  the failsafes in the window (controller ticks, radio frames, sim FC, mission).
Medians over --repeat flights per configuration. A benchmark: it prints, it never fails on
a figure. The machine is shared: run it quiet, repeat, and compare the columns of one run.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import os
import statistics
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from uav_corridor.util.ros_domain import isolate_ros_domain

CONFIGS = ("processes-single", "processes-events", "composed")
TARGETS = {"cpu": 0.35, "latency_p50_ms": 1.0, "latency_p99_ms": 3.0, "jitter_p99_ms": 1.0}
JITTER_KEY = "timer 5 ms wall jitter_ms p99"
COUNTERS = {"controller failsafe ticks": ("position_controller", "failsafe ticks count"),
            "radio failsafe frames": ("radio_bridge", "failsafe frames count"),
            "sim FC failsafes": ("sim_node", "failsafes"),
            "mission failsafes": ("mission_node", "failsafes")}
RATES = {"camera Hz": ("camera_node", "published rate (Hz)"),
         "vision Hz": ("corridor_pose_node", "processed rate (Hz)"),
         "odometry Hz": ("position_controller", "odometry rate (Hz)")}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--sim-seconds", type=float, default=40.0,
                        help="length of the measured window, in sim seconds")
    parser.add_argument("--warmup-s", type=float, default=10.0,
                        help="sim seconds flown before the window opens (start-up, takeoff)")
    parser.add_argument("--configs", default=",".join(CONFIGS),
                        help=f"comma-separated, of {', '.join(CONFIGS)}")
    parser.add_argument("--repeat", type=int, default=1, help="flights per configuration")
    parser.add_argument("--camera-rate", type=float, default=30.0, metavar="HZ")
    parser.add_argument("--radio", choices=("mavlink", "dsm2"), default="mavlink",
                        help="radio link (only MAVLink frames are timed)")
    parser.add_argument("--lockstep", action="store_true",
                        help="keep the sim's lockstep (default: free-running at real time)")
    parser.add_argument("--vision-only", action="store_true",
                        help="the vision-only corridor (default: mocap everywhere, 100 Hz)")
    parser.add_argument("--json", type=Path, default=None, help="also write the figures here")
    parser.add_argument("--out", type=Path, default=None,
                        help="keep each flight's logs and bag under this directory")


@dataclass
class Flight:
    """One configuration's flight: the window's figures."""

    config: str
    cpu: dict[str, float] = field(default_factory=dict)  # process -> cores
    members: dict[str, list[str]] = field(default_factory=dict)  # container -> nodes
    figures: dict[str, float] = field(default_factory=dict)
    counts: dict[str, int] = field(default_factory=dict)
    phase: str = ""
    note: str = ""


@dataclass
class _Window:
    start: dict[str, Any] | None = None
    end: dict[str, Any] | None = None
    jitter: list[float] = field(default_factory=list)
    rates: dict[str, list[float]] = field(default_factory=dict)
    last_sample_s: float = -1.0


def _cpu_s(pid: int) -> float:
    import psutil

    try:
        proc = psutil.Process(pid)
        total = sum(proc.cpu_times()[:2])
        for child in proc.children(recursive=True):
            with contextlib.suppress(psutil.Error):  # a child that just ended
                total += sum(child.cpu_times()[:2])
        return total
    except psutil.Error:
        return float("nan")


def _snapshot(runner: Any, watch: Any) -> dict[str, Any]:
    import psutil

    cpu = {run.name: _cpu_s(run.proc.pid) for run in runner.runs if run.proc is not None}
    cpu["(watch: this process)"] = sum(psutil.Process().cpu_times()[:2])
    return {"wall": time.monotonic(), "cpu": cpu,
            "diag": {k: dict(v) for k, v in watch.diagnostics.items()}}


def _number(diag: dict[str, dict[str, str]], node: str, key: str) -> float:
    try:
        return float(diag.get(node, {})[key])
    except (KeyError, ValueError):
        return float("nan")


def demo_spec(args: argparse.Namespace, out_dir: Path) -> Any:
    """The demo graph with free ports for every link."""
    from uav_corridor.graph.spec import load_graph
    from uav_corridor.mission.demo import DemoOptions, demo_graph
    from uav_corridor.util.paths import config_dir

    base = load_graph(config_dir() / "graphs" / "corridor_flight.yaml", config_dir())
    return demo_graph(base, DemoOptions(radio=args.radio, free_ports=True,
                                        camera_rate_hz=args.camera_rate, duration_s=1e6,
                                        vision_only=args.vision_only,
                                        lockstep=args.lockstep), out_dir)


def configure(spec: Any, config: str, args: argparse.Namespace,
              wire_ports: tuple[int, int] | None) -> Any:
    """One configuration of the demo graph: the wire probe in the links, containers or not,
    the executor (the timing settings are the demo's own, `mission.demo.timing_parameters`)."""
    from uav_corridor.mission.demo import with_parameters
    from uav_corridor.ros.runner import EXECUTOR_ENV

    sets: dict[str, dict[str, Any]] = {}
    if wire_ports is not None:
        sets["sim_node"] = {"vicon.port": wire_ports[0]}
        sets["radio_bridge"] = {"mavlink_url": f"udpout:127.0.0.1:{wire_ports[1]}"}
    spec = with_parameters(spec, sets)
    if config != "composed":
        spec = spec.without_containers()
    return dataclasses.replace(spec, environment={
        **spec.environment, EXECUTOR_ENV: "single" if config == "processes-single" else "events"})


def wire_targets(spec: Any) -> tuple[int, int]:
    """(mocap_bridge's port, the sim's MAVLink port): where the wire probe forwards to."""
    from uav_corridor.mission.demo import node_entry

    mocap = node_entry(spec, "mocap_bridge").parameters["port"]
    return int(mocap), int(node_entry(spec, "sim_node").parameters["radio"]["mavlink_port"])


def fly(config: str, args: argparse.Namespace, out_dir: Path) -> Flight:
    from uav_corridor.mission.demo import corridor_of
    from uav_corridor.tools.bench.station_wire import WireProbe, bag_commands, latencies_ms
    from uav_corridor.tools.bench.station_wire import summary as lat_summary
    from uav_corridor.tools.flights.evidence import find_bag
    from uav_corridor.tools.flights.supervisor import Supervisor

    out_dir.mkdir(parents=True, exist_ok=True)
    spec = demo_spec(args, out_dir)
    probe = WireProbe(*wire_targets(spec)) if args.radio == "mavlink" else None
    spec = configure(spec, config, args,
                     (probe.vicon_port, probe.mavlink_port) if probe else None)
    flight = Flight(config)
    window = _Window()
    supervisor = Supervisor(spec, out_dir / "logs", corridor_of(spec),
                            wall_limit_s=60.0 + 6 * (args.warmup_s + args.sim_seconds),
                            stop_at_mission_end=False)
    for run in supervisor.runner.runs:
        if run.is_container:
            flight.members[run.name] = [m.name for m in run.members]

    def tick(watch: Any, _wall_s: float) -> str:
        t = watch.monitor.sim_time_s
        phase = watch.monitor.phase
        if window.start is None:
            if t >= args.warmup_s:
                window.start = _snapshot(supervisor.runner, watch)
            return ""
        if t - window.last_sample_s >= 1.0:
            window.last_sample_s = t
            diag = watch.diagnostics
            window.jitter.append(_number(diag, "position_controller", JITTER_KEY))
            for name, (node, key) in RATES.items():
                window.rates.setdefault(name, []).append(_number(diag, node, key))
        if t >= args.warmup_s + args.sim_seconds or phase.startswith(("done", "failed")):
            window.end = _snapshot(supervisor.runner, watch)
            flight.phase = phase
            return "window measured"
        return ""

    end = supervisor.run(tick)
    record = probe.stop() if probe is not None else None
    if record is not None:
        import pickle

        (out_dir / "wire.pickle").write_bytes(pickle.dumps(record))
    flight.phase = flight.phase or end.phase
    if window.start is None or window.end is None:
        flight.note = f"no measured window ({end.reason})"
        return flight
    _figures(flight, window, record)
    if record is not None:
        bag = find_bag(out_dir)
        commands = bag_commands(bag) if bag is not None else []
        lat, counts = latencies_ms(record, commands, (window.start["wall"],
                                                      window.end["wall"]))
        stats = lat_summary(lat)
        flight.figures["latency_p50_ms"] = stats["p50_ms"]
        flight.figures["latency_p99_ms"] = stats["p99_ms"]
        flight.counts.update(counts)
    if end.failure:
        flight.note = end.failure
    return flight


def _figures(flight: Flight, window: _Window, record: Any) -> None:
    start, end = window.start, window.end
    assert start is not None and end is not None
    wall_s = end["wall"] - start["wall"]
    sim_s = wall_s
    if record is not None:  # the Vicon frame numbers are sim time, exactly
        frames = [(t, n) for t, n in record.vicon if start["wall"] <= t <= end["wall"]]
        if len(frames) > 100:
            sim_s = (frames[-1][1] - frames[0][1]) / 100.0 * wall_s / (frames[-1][0]
                                                                       - frames[0][0])
    else:
        t0 = _number(start["diag"], "sim_node", "sim time (s)")
        t1 = _number(end["diag"], "sim_node", "sim time (s)")
        sim_s = t1 - t0 if t1 > t0 else wall_s
    flight.figures["sim_s"] = sim_s
    flight.figures["rtf"] = sim_s / wall_s
    for name, cpu1 in end["cpu"].items():
        cpu0 = start["cpu"].get(name, float("nan"))
        flight.cpu[name] = (cpu1 - cpu0) / sim_s
    flight.figures["cpu"] = sum(v for k, v in flight.cpu.items()
                                if k != "sim_node" and not k.startswith("("))
    jitter = [j for j in window.jitter if np.isfinite(j)]
    flight.figures["jitter_p99_ms"] = statistics.median(jitter) if jitter else float("nan")
    flight.figures["jitter_p99_worst_ms"] = max(jitter) if jitter else float("nan")
    for name, values in window.rates.items():
        finite = [v for v in values if np.isfinite(v)]
        flight.figures[name] = statistics.median(finite) if finite else float("nan")
    for name, (node, key) in COUNTERS.items():
        a, b = _number(start["diag"], node, key), _number(end["diag"], node, key)
        flight.counts[name] = int(b - (a if np.isfinite(a) else 0)) if np.isfinite(b) else 0


def _median(flights: list[Flight], pick: Any) -> float:
    values = [v for v in (pick(f) for f in flights) if v is not None and np.isfinite(v)]
    return statistics.median(values) if values else float("nan")


def table(results: dict[str, list[Flight]]) -> str:
    """The side-by-side markdown tables (medians over each configuration's flights)."""
    configs = list(results)
    head = "| | " + " | ".join(configs) + " |\n| --- |" + " --- |" * len(configs)
    rows = [("ground station CPU (cores, all but sim_node)", "cpu", "{:.3f}"),
            ("Vicon datagram -> radio frame p50 (ms)", "latency_p50_ms", "{:.2f}"),
            ("Vicon datagram -> radio frame p99 (ms)", "latency_p99_ms", "{:.2f}"),
            ("controller period jitter p99 (ms, median of 5 s windows)", "jitter_p99_ms",
             "{:.2f}"),
            ("controller period jitter p99 (ms, worst window)", "jitter_p99_worst_ms",
             "{:.2f}"),
            ("camera rate delivered (Hz)", "camera Hz", "{:.1f}"),
            ("vision rate (Hz)", "vision Hz", "{:.1f}"),
            ("odometry at the controller (Hz)", "odometry Hz", "{:.1f}"),
            ("real-time factor", "rtf", "{:.2f}")]
    lines = [head]
    for label, key, fmt in rows:
        cells = [fmt.format(_median(results[c], lambda f, k=key: f.figures.get(k)))
                 for c in configs]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    for name in (*COUNTERS, "frames timed"):
        cells = [f"{_median(results[c], lambda f, n=name: f.counts.get(n)):.0f}"
                 for c in configs]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines.append("| flights (final phase) | " + " | ".join(
        ", ".join(f.phase or f.note or "?" for f in results[c]) for c in configs) + " |")
    processes = sorted({p for c in configs for f in results[c] for p in f.cpu})
    cpu = ["", "CPU per process (CPU seconds per flight second):", "", head]
    for proc in processes:
        cells = []
        for c in configs:
            value = _median(results[c], lambda f, p=proc: f.cpu.get(p))
            cells.append("" if not np.isfinite(value) else f"{value:.3f}")
        members = next((f.members[proc] for c in configs for f in results[c]
                        if proc in f.members), None)
        label = f"{proc} ({', '.join(members)})" if members else proc
        cpu.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines + cpu)


def run(args: argparse.Namespace) -> int:
    configs = [c.strip() for c in args.configs.split(",") if c.strip()]
    unknown = set(configs) - set(CONFIGS)
    if unknown:
        from uav_corridor.tools.errors import UsageError

        raise UsageError(f"unknown configurations {sorted(unknown)} (of {list(CONFIGS)})")

    # a DDS domain of this run only: another graph on this machine would otherwise meet
    # this one's nodes (held until it returns)
    _claim = isolate_ros_domain()
    root = args.out or Path(tempfile.mkdtemp(prefix="bench_station_"))
    results: dict[str, list[Flight]] = {c: [] for c in configs}
    print(f"bench station: {len(configs)} configurations x {args.repeat}, window "
          f"{args.sim_seconds:g} sim s after {args.warmup_s:g} s, camera "
          f"{args.camera_rate:g} Hz, radio {args.radio}, "
          f"{'lockstep' if args.lockstep else 'free-running'}; flights in {root}", flush=True)
    for k in range(args.repeat):
        for config in configs:  # interleaved: the machine's load hits every column alike
            flight = fly(config, args, root / f"{config}-{k}")
            results[config].append(flight)
            flight.counts["load x100"] = round(100 * os.getloadavg()[0])
            print(f"  {config} #{k + 1}: cpu {flight.figures.get('cpu', float('nan')):.3f}, "
                  f"latency p50 {flight.figures.get('latency_p50_ms', float('nan')):.2f} ms, "
                  f"rtf {flight.figures.get('rtf', float('nan')):.2f}, load average "
                  f"{os.getloadavg()[0]:.1f}, {flight.phase or flight.note}", flush=True)
    text = table(results)
    print()
    print(text)
    print(f"\ntargets: ground station <= {TARGETS['cpu']} core, latency p50 <= "
          f"{TARGETS['latency_p50_ms']} ms and p99 <= {TARGETS['latency_p99_ms']} ms, "
          f"jitter p99 <= {TARGETS['jitter_p99_ms']} ms (quiet machine)")
    if args.json is not None:
        args.json.write_text(json.dumps({c: [dataclasses.asdict(f) for f in fl]
                                         for c, fl in results.items()}, indent=1))
    return 0
