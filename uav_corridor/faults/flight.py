"""Fly one fault scenario: the demo's closed-loop graph with fault links spliced in.

The corridor-flight graph (`mission.demo.demo_graph`, fast mode, lockstep) is started with
its links re-pointed by parameters only: the sim sends Vicon to the proxy's `vicon` link,
which forwards to mocap_bridge; radio_bridge sends DSM2 / MAVLink to the proxy's `radio`
links, which forward to the sim's receivers (and MAVLink telemetry back); camera_node opens
the MJPEG relay, which reads the sim's video link. Simulated time for the scripts is read
off the Vicon wire (frame number / rate), so the faults hit the same flight moment at any
real-time factor. Steps anchored on a mission phase are armed when the mission node
publishes that phase; node kills go through `GraphRunner.kill` (SIGKILL), and the graph
entry's restart policy decides what follows.

The flight's record (`FaultFlightRecord`, written as faults.json next to the bag) says what
was injected when; `faults.outcomes` judges the recorded flight.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from uav_corridor.faults.mjpeg_relay import MjpegFaultRelay
from uav_corridor.faults.scenarios import Scenario
from uav_corridor.faults.schedule import FaultSchedule, SimClock
from uav_corridor.faults.script import Step
from uav_corridor.faults.udp_proxy import FaultProxy, LinkConfig, UdpFaultLink, vicon_frame_tap
from uav_corridor.graph.spec import GraphSpec, load_graph
from uav_corridor.mission.demo import DemoOptions, corridor_of, demo_graph, with_parameters
from uav_corridor.paths import config_dir
from uav_corridor.util.net import LOOPBACK, free_port

GRAPH = "corridor_flight"
#: wall time for the nodes to come up and the mission to start
STARTUP_S = 90.0
#: below this height above the floor (and disarmed) the vehicle is on the floor
ON_FLOOR_M = 0.15


@dataclass(frozen=True)
class FlightOptions:
    vehicle: str = "quad_plus"
    radio: str = ""  # "" = the scenario's
    speed_m_s: float = 0.4
    wall_limit_s: float = 300.0
    vicon_rate_hz: float = 100.0  # the sim's vicon.rate_hz (the Vicon wire clock)


@dataclass
class FaultFlightRecord:
    """What was flown and injected; sim times on the Vicon wire clock."""

    scenario: str
    out_dir: str
    expected: str
    bag: str = ""
    applied: list[dict[str, Any]] = field(default_factory=list)
    kills: list[dict[str, Any]] = field(default_factory=list)
    events: list[dict[str, Any]] = field(default_factory=list)
    proxy: dict[str, dict[str, int]] = field(default_factory=dict)
    relay: dict[str, int] = field(default_factory=dict)
    mission_phase: str = ""
    stop_reason: str = ""
    failure: str = ""
    wall_s: float = 0.0
    sim_end_s: float = 0.0
    checks: list[dict[str, Any]] = field(default_factory=list)

    def write(self, path: Path) -> None:
        path.write_text(json.dumps(dataclasses.asdict(self), indent=1, default=str))

    @classmethod
    def read(cls, path: Path) -> FaultFlightRecord:
        return cls(**json.loads(path.read_text()))

    def windows(self, target: str, kind: str) -> list[tuple[float, float]]:
        """(start_s, end_s) of the applied faults of one target and kind."""
        return [(a["start_s"], a["end_s"]) for a in self.applied
                if a["target"] == target and a["kind"] == kind]


@dataclass
class _Links:
    clock: SimClock
    schedules: dict[str, FaultSchedule]
    proxy: FaultProxy
    relay: MjpegFaultRelay
    ports: dict[str, int]


def _open_links(scenario: Scenario, options: FlightOptions) -> _Links:
    clock = SimClock()
    schedules = {name: FaultSchedule() for name in ("vicon", "radio", "camera")}
    ports = {name: free_port() for name in ("mocap", "dsm2_sim", "mavlink_sim", "video_sim")}
    proxy = FaultProxy()
    seed = scenario.seed
    try:
        proxy.add(UdpFaultLink(LinkConfig("vicon", ports["mocap"], seed=seed),
                               schedules["vicon"], clock,
                               tap=vicon_frame_tap(clock.observe, options.vicon_rate_hz)))
        proxy.add(UdpFaultLink(LinkConfig("dsm2", ports["dsm2_sim"], seed=seed),
                               schedules["radio"], clock))
        proxy.add(UdpFaultLink(LinkConfig("mavlink", ports["mavlink_sim"], seed=seed),
                               schedules["radio"], clock))
        relay = MjpegFaultRelay(f"http://{LOOPBACK}:{ports['video_sim']}/stream.mjpg",
                                schedules["camera"], clock, seed=seed)
    except BaseException:
        proxy.close()
        raise
    return _Links(clock, schedules, proxy, relay, ports)


def fault_graph(base: GraphSpec, scenario: Scenario, options: FlightOptions, out_dir: Path,
                links: _Links) -> GraphSpec:
    """The demo graph with every link through the fault proxy / relay and the scenario's
    restart policies."""
    demo = DemoOptions(options.vehicle, "", options.radio or scenario.radio, options.speed_m_s,
                       True, options.wall_limit_s, scenario.corridor_length_m,
                       scenario.hover_s)
    spec = demo_graph(base, demo, out_dir)
    p = links.ports
    spec = with_parameters(spec, {
        "sim_node": {"vicon.port": links.proxy["vicon"].port, "vicon.host": LOOPBACK,
                     "radio.dsm2_port": p["dsm2_sim"], "radio.mavlink_port": p["mavlink_sim"],
                     "camera.video_port": p["video_sim"]},
        "mocap_bridge": {"port": p["mocap"]},
        "radio_bridge": {"dsm2_host": LOOPBACK, "dsm2_port": links.proxy["dsm2"].port,
                         "mavlink_url": f"udpout:{LOOPBACK}:{links.proxy['mavlink'].port}"},
        "camera_node": {"source": links.relay.url},
    })
    policies = dict(scenario.restart)
    unknown = set(policies) - {n.name for n in spec.nodes}
    if unknown:
        raise ValueError(f"scenario {scenario.name}: no nodes {sorted(unknown)} to restart")
    nodes = tuple(dataclasses.replace(n, restart=policies[n.name]) if n.name in policies
                  else n for n in spec.nodes)
    return dataclasses.replace(spec, nodes=nodes)


class FaultFlight:
    """`FaultFlight(scenario, out_dir).run()` -> the record (also written as faults.json)."""

    def __init__(self, scenario: Scenario, out_dir: Path,
                 options: FlightOptions | None = None, status: Any = None) -> None:
        self.scenario = scenario
        self.out_dir = Path(out_dir)
        self.options = options or FlightOptions()
        self.status = status  # called with a one-line status now and then (or None)
        base = load_graph(config_dir() / "graphs" / f"{GRAPH}.yaml", config_dir())
        self.corridor = corridor_of(base, scenario.corridor_length_m)
        self._base = base
        self.record = FaultFlightRecord(scenario.name, str(self.out_dir), scenario.expected)

    def run(self) -> FaultFlightRecord:
        from uav_corridor.graph.runner import GraphRunner

        self.out_dir.mkdir(parents=True, exist_ok=True)
        links = _open_links(self.scenario, self.options)
        started = time.monotonic()
        runner = None
        try:
            links.proxy.start()
            links.relay.start()  # its port is known once it listens
            spec = fault_graph(self._base, self.scenario, self.options, self.out_dir, links)
            runner = GraphRunner(spec, self.out_dir / "logs")
            runner.start()
            self._fly(runner, links, started)
        finally:
            if runner is not None:
                runner.stop()
            links.relay.close()
            links.proxy.close()
            self.record.proxy = links.proxy.counters()
            self.record.relay = dict(links.relay.counters)
            self.record.wall_s = time.monotonic() - started
        from uav_corridor.faults.evidence import find_bag

        bag = find_bag(self.out_dir)
        self.record.bag = str(bag) if bag is not None else ""
        self.record.write(self.out_dir / "faults.json")
        return self.record

    # --- the watch loop --------------------------------------------------------------------

    def _fly(self, runner: Any, links: _Links, started: float) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        context = rclpy.context.Context()
        rclpy.init(context=context,
                   signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        monitor = _monitor(self.corridor, context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(monitor)
        try:
            self._watch(runner, links, started, monitor, executor)
        finally:
            executor.shutdown()
            monitor.destroy_node()
            rclpy.try_shutdown(context=context)

    def _watch(self, runner: Any, links: _Links, started: float, monitor: Any,
               executor: Any) -> None:
        pending: list[Step] = list(self.scenario.steps)
        anchors: dict[str, float] = {"": 0.0}
        kills: list[tuple[float, Step]] = []
        was_armed = False
        disarmed_since: float | None = None
        last_status = 0.0
        record = self.record
        while True:
            executor.spin_once(timeout_sec=0.02)
            now = links.clock.now()
            for event in runner.poll():
                record.events.append({"kind": event.kind, "name": event.name,
                                      "exit_code": event.exit_code, "t_s": now,
                                      "detail": event.detail})
                if event.kind == "failed":
                    record.failure = f"{event.name} exited with code {event.exit_code}"
            phase = monitor.phase.split(":")[0].strip()
            if phase and phase not in anchors and math.isfinite(now):
                anchors[phase] = now
            for step in [s for s in pending if s.phase in anchors]:
                pending.remove(step)
                anchor = anchors[step.phase]
                if step.is_kill:
                    kills.append((step.start_s(anchor), step))
                    continue
                fault = step.fault(anchor)
                links.schedules[step.target].add(fault)
                record.applied.append({"target": step.target, "kind": step.kind,
                                       "start_s": fault.start_s, "end_s": fault.end_s,
                                       "probability": fault.probability,
                                       "step": step.describe()})
            for due in [k for k in kills if now >= k[0]]:
                kills.remove(due)
                runner.kill(due[1].node)
                record.kills.append({"node": due[1].node, "t_s": now,
                                     "step": due[1].describe()})
            armed = monitor.sim_armed
            was_armed = was_armed or armed is True
            if was_armed and armed is False:
                disarmed_since = now if disarmed_since is None else disarmed_since
            else:
                disarmed_since = None
            wall = time.monotonic() - started
            if self.status is not None and wall - last_status > 1.0:
                last_status = wall
                self.status(monitor.status_line())
            reason = self._stop_reason(monitor.phase, now, pending, kills, disarmed_since,
                                       monitor.position, wall)
            if record.failure or reason:
                record.stop_reason = reason or record.failure
                record.mission_phase = monitor.phase
                record.sim_end_s = now
                return

    def _stop_reason(self, mission_phase: str, now_s: float, pending: list[Step],
                     kills: list[Any], disarmed_since_s: float | None,
                     position: tuple[float, float, float] | None, wall_s: float) -> str:
        if wall_s > self.options.wall_limit_s:
            return f"wall-time limit of {self.options.wall_limit_s:g} s reached"
        if not mission_phase and wall_s > STARTUP_S:
            return "the mission did not start"
        finished = mission_phase.startswith(("done", "failed"))
        if self.scenario.end == "mission":
            return f"mission {mission_phase}" if finished else ""
        # "landed": every scripted fault that ends has ended, and the vehicle has rested
        # disarmed on the floor for settle_s since then
        ends = [a["end_s"] for a in self.record.applied if math.isfinite(a["end_s"])]
        settled_from = max([*ends, disarmed_since_s or math.inf])
        floor_z = self.corridor.origin_m[2] - self.corridor.half_height_m
        on_floor = position is not None and position[2] - floor_z < ON_FLOOR_M
        if not pending and not kills and disarmed_since_s is not None and on_floor and \
                now_s >= settled_from + self.scenario.settle_s:
            return "landed: disarmed on the floor"
        return ""


def _monitor(corridor: Any, context: Any) -> Any:
    """The demo's FlightMonitor, plus the sim's armed flag from its /diagnostics."""
    from diagnostic_msgs.msg import DiagnosticArray

    from uav_corridor.ros import qos, topics
    from uav_corridor.ros.monitor import FlightMonitor

    monitor = FlightMonitor(corridor, context=context)
    monitor.sim_armed = None

    def on_diagnostics(msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name == "sim_node":
                for kv in status.values:
                    if kv.key == "armed":
                        monitor.sim_armed = kv.value == "True"

    monitor.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, on_diagnostics,
                                qos.DIAGNOSTICS)
    return monitor
