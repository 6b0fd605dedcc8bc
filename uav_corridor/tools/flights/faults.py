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
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from uav_corridor.faults.mjpeg_relay import MjpegFaultRelay
from uav_corridor.faults.proxy_process import LinkSpec, ProxyProcess
from uav_corridor.faults.scenarios import Scenario
from uav_corridor.faults.schedule import Fault, FaultSchedule
from uav_corridor.faults.script import Step
from uav_corridor.faults.udp_proxy import LinkConfig
from uav_corridor.graph.spec import GraphSpec, load_graph
from uav_corridor.mission.demo import DemoOptions, corridor_of, demo_graph, with_parameters
from uav_corridor.util.net import LOOPBACK, free_port
from uav_corridor.util.paths import config_dir

GRAPH = "corridor_flight"
#: wall time for the nodes to come up and the mission to start
STARTUP_S = 90.0
#: below this height above the floor (and disarmed) the vehicle is on the floor
ON_FLOOR_M = 0.15
#: sim time a flight goes on after the mission ended, so the recorder has its last messages
RECORD_TAIL_S = 1.0
#: a flight whose vehicle has not armed this long into the first hover stops as failed
NOT_ARMED_S = 5.0
#: a "landed" flight whose mission ended stops this many settle times later even if the
#: vehicle is not resting disarmed on the floor (the checks then say what it did)
SETTLE_LIMIT = 4.0


@dataclass(frozen=True)
class FlightOptions:
    vehicle: str = "quad_plus"
    radio: str = ""  # "" = the scenario's
    speed_m_s: float = 0.4
    wall_limit_s: float = 300.0
    vicon_rate_hz: float = 100.0  # the sim's vicon.rate_hz (the Vicon wire clock)
    #: the sim's pacing on top of the lockstep: faster than real time, every wall-clock
    #: hiccup of a wire link would become a longer gap in sim time (an unscripted fault);
    #: below it, the 2-core machine has headroom for the backlog after a blackout (R11)
    max_real_time_factor: float = 0.7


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
    radio: str = ""
    thresholds: dict[str, float] = field(default_factory=dict)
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
    proxy: ProxyProcess
    camera: FaultSchedule
    relay: MjpegFaultRelay
    ports: dict[str, int]

    def add(self, target: str, fault: Fault) -> None:
        if target == "camera":
            self.camera.add(fault)
        else:
            self.proxy.add(target, fault)


def _open_links(scenario: Scenario, options: FlightOptions) -> _Links:
    """The proxy process (Vicon link, both radio links) and the camera relay, not started."""
    ports = {name: free_port() for name in ("mocap", "dsm2_sim", "mavlink_sim", "video_sim")}
    seed = scenario.seed
    proxy = ProxyProcess([
        LinkSpec(LinkConfig("vicon", ports["mocap"], seed=seed), "vicon", vicon_clock=True),
        LinkSpec(LinkConfig("dsm2", ports["dsm2_sim"], seed=seed), "radio"),
        LinkSpec(LinkConfig("mavlink", ports["mavlink_sim"], seed=seed), "radio"),
    ], options.vicon_rate_hz)
    camera = FaultSchedule()
    relay = MjpegFaultRelay(f"http://{LOOPBACK}:{ports['video_sim']}/stream.mjpg", camera,
                            proxy.clock, seed=seed)
    return _Links(proxy, camera, relay, ports)


def fault_graph(base: GraphSpec, scenario: Scenario, options: FlightOptions, out_dir: Path,
                links: _Links) -> GraphSpec:
    """The demo graph with every link through the fault proxy / relay and the scenario's
    restart policies."""
    demo = DemoOptions(options.vehicle, "", options.radio or scenario.radio, options.speed_m_s,
                       True, options.wall_limit_s, scenario.corridor_length_m,
                       scenario.hover_s, vision_only=scenario.vision_only)
    spec = demo_graph(base, demo, out_dir)
    p = links.ports
    extra: dict[str, dict[str, Any]] = {}
    for node, dotted, value in scenario.parameters:
        extra.setdefault(node, {})[dotted] = value
    if extra:
        spec = with_parameters(spec, extra)
    spec = with_parameters(spec, {
        "sim_node": {"vicon.port": links.proxy.port("vicon"), "vicon.host": LOOPBACK,
                     "real_time_factor": options.max_real_time_factor,
                     "radio.dsm2_port": p["dsm2_sim"], "radio.mavlink_port": p["mavlink_sim"],
                     "camera.video_port": p["video_sim"]},
        "mocap_bridge": {"port": p["mocap"]},
        "radio_bridge": {"dsm2_host": LOOPBACK, "dsm2_port": links.proxy.port("dsm2"),
                         "mavlink_url": f"udpout:{LOOPBACK}:{links.proxy.port('mavlink')}"},
        "camera_node": {"source": links.relay.url},
    })
    policies = dict(scenario.restart)
    unknown = set(policies) - {n.name for n in spec.nodes}
    if unknown:
        raise ValueError(f"scenario {scenario.name}: no nodes {sorted(unknown)} to restart")
    nodes = tuple(dataclasses.replace(n, restart=policies[n.name]) if n.name in policies
                  else n for n in spec.nodes)
    return dataclasses.replace(spec, nodes=nodes)


def failsafe_thresholds(spec: GraphSpec) -> dict[str, float]:
    """The failsafe thresholds the graph's nodes will run with (their merged parameters)."""
    from uav_corridor.control.arming import ArmingConfig
    from uav_corridor.control.config import FailsafeConfig, MissionConfig, NotFlyingConfig
    from uav_corridor.control.radio import RadioLimits
    from uav_corridor.graph.runner import merged_parameters
    from uav_corridor.ros.velocity_observer import VelocityObserverConfig
    from uav_corridor.sim.flight_controller import FlightControllerConfig
    from uav_corridor.util.config import build
    from uav_corridor.vision.frozen import FrozenParams

    params = {e.name: merged_parameters(e, spec.use_sim_time) for e in spec.nodes}
    pc = params["position_controller"]
    controller = build(FailsafeConfig, pc.get("failsafe", {}))
    not_flying = build(NotFlyingConfig, pc.get("not_flying", {}))
    mission = build(MissionConfig, pc.get("mission", {}))
    arming = build(ArmingConfig, params["radio_bridge"].get("arming", {}))
    frozen = build(FrozenParams, params.get("vanishing_point_node", {}).get("frozen", {}))
    fc = build(FlightControllerConfig, params["sim_node"].get("fc", {}))
    radio = build(RadioLimits, params["radio_bridge"].get("limits", {}))
    observer_params, observer = params["velocity_observer"], VelocityObserverConfig()
    return {"odometry_timeout_s": controller.odometry_timeout_s,
            "hold_s": controller.hold_s, "descent_thrust_ratio": controller.descent_thrust_ratio,
            "disarm_after_s": controller.disarm_after_s,
            "vision_timeout_s": controller.vision_timeout_s,
            "velocity_decay_s": controller.velocity_decay_s,
            "observer_max_gap_s": float(observer_params.get("max_gap_s", observer.max_gap_s)),
            "observer_predict_after_s": float(observer_params.get("predict_after_s",
                                                                  observer.predict_after_s)),
            "observer_vision_lead_s": float(observer_params.get("vision_lead_s",
                                                                observer.vision_lead_s)),
            "observer_vision_stamp_delay_s": float(observer_params.get("vision", {}).get(
                "stamp_delay_s", observer.vision.stamp_delay_s)),
            "radio_command_timeout_s": radio.command_timeout_s,
            "fc_failsafe_timeout_s": fc.failsafe_timeout_s,
            "fc_failsafe_descent_hover_ratio": fc.failsafe_descent_hover_ratio,
            "fc_failsafe_disarm_after_s": fc.failsafe_disarm_after_s,
            "fc_refuse_arm_requests": float(fc.refuse_arm_requests),
            "not_flying_window_s": not_flying.window_s,
            "not_flying_accel_deficit_m_s2": not_flying.accel_deficit_m_s2,
            "not_flying_confirm_s": not_flying.confirm_s,
            "arm_confirm_timeout_s": mission.arm_confirm_timeout_s,
            "arming_retry_s": arming.retry_s, "arming_timeout_s": arming.timeout_s,
            "frozen_max_unchanged_frames": float(frozen.max_unchanged_frames),
            "frozen_min_unchanged_s": frozen.min_unchanged_s,
            "camera_rate_hz": float(params.get("camera_node", {}).get("rate_hz", 15.0))}


class FaultFlight:
    """`FaultFlight(scenario, out_dir).run()` -> the record (also written as faults.json)."""

    def __init__(self, scenario: Scenario, out_dir: Path,
                 options: FlightOptions | None = None,
                 status: Callable[[str], None] | None = None) -> None:
        self.scenario = scenario
        self.out_dir = Path(out_dir)
        self.options = options or FlightOptions()
        self.status = status  # called with a one-line status now and then (or None)
        base = load_graph(config_dir() / "graphs" / f"{GRAPH}.yaml", config_dir())
        self.corridor = corridor_of(base, scenario.corridor_length_m)
        self._base = base
        self.record = FaultFlightRecord(scenario.name, str(self.out_dir), scenario.expected)

    def run(self) -> FaultFlightRecord:
        from uav_corridor.tools.flights.supervisor import Supervisor

        self.out_dir.mkdir(parents=True, exist_ok=True)
        links = _open_links(self.scenario, self.options)
        try:
            links.proxy.start()
            links.relay.start()  # its port is known once it listens
            spec = fault_graph(self._base, self.scenario, self.options, self.out_dir, links)
            self.record.thresholds = failsafe_thresholds(spec)
            self.record.radio = self.options.radio or self.scenario.radio
            supervisor = Supervisor(spec, self.out_dir / "logs", self.corridor,
                                    wall_limit_s=self.options.wall_limit_s, startup_s=STARTUP_S,
                                    status=self.status, status_period_s=1.0,
                                    stop_at_mission_end=False, spin_s=0.02)
            turn = _Turn(self, supervisor.runner, links)
            end = supervisor.run(turn.tick, turn.on_event)
            if end.failure:
                self.record.failure = self.record.failure or end.failure
            if not self.record.stop_reason:
                self.record.stop_reason = end.reason
                self.record.mission_phase = end.phase
                self.record.sim_end_s = links.proxy.clock()
            self.record.wall_s = end.wall_s
        finally:
            links.relay.close()
            self.record.proxy = links.proxy.close()
            self.record.relay = dict(links.relay.counters)
        from uav_corridor.tools.flights.evidence import find_bag

        bag = find_bag(self.out_dir)
        self.record.bag = str(bag) if bag is not None else ""
        self.record.write(self.out_dir / "faults.json")
        return self.record

    def _arm_steps(self, state: _WatchState, links: _Links) -> None:
        """Steps whose phase has begun: faults go to their link, kills wait their time."""
        for step in [s for s in state.pending if s.phase in state.anchors]:
            state.pending.remove(step)
            anchor = state.anchors[step.phase]
            if step.is_kill:
                state.kills.append((step.start_s(anchor), step))
                continue
            fault = step.fault(anchor)
            links.add(step.target, fault)
            self.record.applied.append({"target": step.target, "kind": step.kind,
                                        "start_s": fault.start_s, "end_s": fault.end_s,
                                        "probability": fault.probability,
                                        "step": step.describe()})

    def _stop_reason(self, state: _WatchState, mission_phase: str, now_s: float,
                     position: tuple[float, float, float] | None) -> str:
        """The scenario's end (the supervisor ends the flight on time limits and deaths)."""
        flying_since = state.anchors.get("hover_start", math.inf)
        if not state.was_armed and now_s > flying_since + NOT_ARMED_S:
            self.record.failure = (f"the vehicle never armed ({NOT_ARMED_S:g} s into the "
                                   "mission's first hover)")
            return self.record.failure
        if self.scenario.end == "mission":  # a moment more, for the bag to get the last phase
            done = state.finished_s is not None and now_s >= state.finished_s + RECORD_TAIL_S
            return f"mission {mission_phase}" if done else ""
        # "landed": every step is done, every scripted fault that ends has ended, and the
        # vehicle has rested disarmed on the floor for settle_s since then; or the mission
        # ended that long ago and it still is not (give up after SETTLE_LIMIT x settle_s)
        settle = self.scenario.settle_s
        ends = [a["end_s"] for a in self.record.applied if math.isfinite(a["end_s"])]
        if state.pending or state.kills:
            return ""
        since = state.disarmed_since_s
        floor_z = self.corridor.origin_m[2] - self.corridor.half_height_m
        on_floor = position is not None and position[2] - floor_z < ON_FLOOR_M
        if since is not None and on_floor and now_s >= max([*ends, since]) + settle:
            return "landed: disarmed on the floor"
        if state.finished_s is not None and \
                now_s >= max([*ends, state.finished_s]) + SETTLE_LIMIT * settle:
            return f"mission {mission_phase}"
        return ""


class _Turn:
    """One fault flight's work on every turn of the supervisor's loop."""

    def __init__(self, flight: FaultFlight, runner: Any, links: _Links) -> None:
        self.flight, self.runner, self.links = flight, runner, links
        self.state = _WatchState(list(flight.scenario.steps))

    def on_event(self, event: Any, wall_s: float) -> None:
        self.flight.record.events.append({
            "kind": event.kind, "name": event.name, "exit_code": event.exit_code,
            "t_s": self.links.proxy.clock(), "wall_s": wall_s, "detail": event.detail})

    def tick(self, watch: Any, wall_s: float) -> str:
        flight, state, monitor = self.flight, self.state, watch.monitor
        record, now = flight.record, self.links.proxy.clock()
        phase = monitor.phase.split(":")[0].strip()
        if phase and phase not in state.anchors and math.isfinite(now):
            state.anchors[phase] = now
        flight._arm_steps(state, self.links)
        for due in [k for k in state.kills if now >= k[0]]:
            state.kills.remove(due)
            self.runner.kill(due[1].node)
            record.kills.append({"node": due[1].node, "t_s": now, "wall_s": wall_s,
                                 "step": due[1].describe()})
        armed = watch.value("sim_node", "armed")
        state.observe(now, None if armed is None else armed == "True", monitor.phase)
        reason = flight._stop_reason(state, monitor.phase, now, monitor.position)
        if reason:
            record.stop_reason = reason
            record.mission_phase = monitor.phase
            record.sim_end_s = now
        return reason


@dataclass
class _WatchState:
    """What the watch loop keeps between its turns (sim times on the Vicon wire clock)."""

    pending: list[Step]
    anchors: dict[str, float] = field(default_factory=lambda: {"": 0.0})
    kills: list[tuple[float, Step]] = field(default_factory=list)
    was_armed: bool = False
    disarmed_since_s: float | None = None
    finished_s: float | None = None

    def observe(self, now_s: float, armed: bool | None, mission_phase: str) -> None:
        self.was_armed = self.was_armed or armed is True
        if self.was_armed and armed is False:
            self.disarmed_since_s = now_s if self.disarmed_since_s is None \
                else self.disarmed_since_s
        else:
            self.disarmed_since_s = None
        if self.finished_s is None and mission_phase.startswith(("done", "failed")):
            self.finished_s = now_s
