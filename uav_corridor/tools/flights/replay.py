"""A recorded flight replayed through the vision nodes and the observer, without the sim.

`replay_estimate(flight_dir, out_dir)` takes a flight directory of `./run demo`
(`<out>/<stamp>/`: the bag `flight/` and the parameter files its nodes ran with,
`logs/<node>.params.yaml`) and starts, in a DDS domain of its own
(`util.ros_domain`), vanishing_point_node, corridor_pose_node, visual_odometry_node and
velocity_observer with those very parameter files, and a bag_recorder of what comes out.
Once every subscription is matched, a bag_player plays the flight's inputs (PLAYED) with
/clock from the bag at the sim's own /clock rate. Of the images, only those the flight's
vanishing_point_node processed (the stamps of its /vision/segments) are played: on a loaded
machine the flight's vision skipped frames, and a replay that processed others would run
another visual odometry. They are spread IMAGE_SPACING_S apart in bag time (the flight's
recorder logged some at one instant). `PlayedInputs` says what the bag cannot give back:
frames the flight's vision processed that never reached its recorder, and stamps that
several images share (docs/visual_odometry.md, "Replay", for what these cost).

`compare(flight_bag, replay_bag, t0_s, t1_s)` is the difference between the two bags'
/state/odometry positions over [t0_s, t1_s) (`position_difference`: the replay interpolated
at the flight's stamps).
"""

from __future__ import annotations

import collections
import contextlib
import heapq
import json
import math
import os
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from uav_corridor.graph.runner import GraphRunner, NodeEvent, tail
from uav_corridor.graph.spec import GraphSpec, NodeEntry

#: the flight's inputs to the ground station's estimation
PLAYED = ("/camera/image_raw", "/camera/camera_info", "/mocap/uav/pose",
          "/cmd/attitude_thrust")
IMAGES = "/camera/image_raw"
SEGMENTS = "/vision/segments"
ODOMETRY = "/state/odometry"
VISION_ODOMETRY = "/vision/odometry"
#: the nodes replayed, each with the parameter file the flight wrote for it
NODES = ("vanishing_point_node", "corridor_pose_node", "visual_odometry_node",
         "velocity_observer")
#: what the replay records
RECORDED = (ODOMETRY, VISION_ODOMETRY, SEGMENTS, "/vision/rotation", "/vision/corridor_offset")
#: subscriptions that must be matched before anything is played (topic: subscribers): the
#: inputs' readers among the nodes, and the recorder's (its discovery runs on the wall clock)
READY = {IMAGES: 2, "/camera/camera_info": 3, "/mocap/uav/pose": 1, "/cmd/attitude_thrust": 1,
         SEGMENTS: 2, "/vision/rotation": 4, "/vision/corridor_offset": 2,
         VISION_ODOMETRY: 2, ODOMETRY: 2, "/clock": len(NODES)}
#: bag-time period of the replay's /clock: the sim's (sim_node clock_rate_hz 1000), so the
#: observer stamps the commands' arrival as finely as in the flight
CLOCK_PERIOD_S = 0.001
#: bag time between two images played: the flight's recorder got some in bursts (same log
#: time: the sim's clock stood while the vision worked) and vanishing_point_node, which keeps
#: only the newest image, would drop all but the last of a burst
IMAGE_SPACING_S = 0.03
#: after the player's last message: the replay is over when no output came for this long
SETTLE_S = 2.0
#: wall time the nodes have to start and subscribe
STARTUP_S = 180.0


class ReplayError(RuntimeError):
    """The flight directory lacks its bag or a parameter file, or the replay failed."""


@dataclass(frozen=True)
class Comparison:
    """Position difference flight - replay (world frame, m) at `samples` stamps of the
    flight, from first_s to last_s (nan without samples)."""

    first_s: float
    last_s: float
    samples: int
    rms_m: float  # of the 3-D difference's norm
    rms_axes_m: tuple[float, float, float]  # x, y, z
    max_m: float


@dataclass(frozen=True)
class PlayedInputs:
    """What the replay can give the vision, against what the flight's vision had."""

    images: int  # image messages played
    frames: int  # distinct image stamps played
    shared_stamps: int  # stamps carried by several (different) images: the vision pairs its
    #                     outputs by stamp, so which image went with which output is open
    missing: int  # frames the flight's vision processed that its bag lacks (lost on the way
    #               to the recorder): the replay's visual odometry runs without them


@dataclass(frozen=True)
class ReplayRun:
    bag: Path  # the replay's recording
    inputs: PlayedInputs
    frames_processed: int  # distinct stamps the replay's vanishing_point_node processed
    wall_s: float


def position_difference(t_ref_s: np.ndarray, p_ref_m: np.ndarray, t_s: np.ndarray,
                        p_m: np.ndarray, t0_s: float = -math.inf,
                        t1_s: float = math.inf) -> Comparison:
    """RMS (3-D and per axis) and max of p_ref - p over the reference's stamps in
    [t0_s, t1_s) that the other series spans, the other interpolated linearly at them.
    Positions are (N, 3); repeated stamps of the other keep their first sample."""
    t_ref_s, t_s = np.asarray(t_ref_s, float), np.asarray(t_s, float)
    p_ref_m = np.asarray(p_ref_m, float).reshape(-1, 3)
    p_m = np.asarray(p_m, float).reshape(-1, 3)
    order = np.argsort(t_s, kind="stable")
    t_s, p_m = t_s[order], p_m[order]
    keep = np.r_[True, np.diff(t_s) > 0] if len(t_s) else np.zeros(0, bool)
    t_s, p_m = t_s[keep], p_m[keep]
    mask = (t_ref_s >= t0_s) & (t_ref_s < t1_s)
    if len(t_s):
        mask &= (t_ref_s >= t_s[0]) & (t_ref_s <= t_s[-1])
    else:
        mask[:] = False
    if not mask.any():
        return Comparison(math.nan, math.nan, 0, math.nan, (math.nan, math.nan, math.nan),
                          math.nan)
    stamps = t_ref_s[mask]
    other = np.column_stack([np.interp(stamps, t_s, p_m[:, k]) for k in range(3)])
    d = p_ref_m[mask] - other
    norm = np.linalg.norm(d, axis=1)
    x, y, z = (float(v) for v in np.sqrt(np.mean(d * d, axis=0)))
    return Comparison(float(stamps.min()), float(stamps.max()), int(mask.sum()),
                      float(np.sqrt(np.mean(norm * norm))),
                      (x, y, z), float(norm.max()))


def flight_bag(flight_dir: Path) -> Path:
    """The bag of a flight directory (`flight/`, as the demo writes it)."""
    bag = Path(flight_dir) / "flight"
    if not (bag / "metadata.yaml").is_file() and not any(bag.glob("*.mcap")):
        raise ReplayError(f"no flight bag in {flight_dir} (expected {bag}/, as `./run demo` "
                          "writes it)")
    return bag


def vision_window(flight_dir: Path) -> tuple[float, float] | None:
    """The vision-only segment (hand-over, re-acquisition; sim time) from the flight's
    report.json, or None (no report, or no such segment)."""
    try:
        report = json.loads((Path(flight_dir) / "report.json").read_text())
        segment = report["metrics"]["vision_only"]
        t0, t1 = float(segment["start_s"]), float(segment["end_s"])
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return t0, (t1 if math.isfinite(t1) else math.inf)


def odometry_positions(bag: Path) -> tuple[np.ndarray, np.ndarray]:
    """Stamps (N,) and positions (N, 3) of a bag's /state/odometry."""
    from uav_corridor.bag.reader import read_messages
    from uav_corridor.ros.conversions.odometry import odometry_to_estimate

    rows = [odometry_to_estimate(m) for _t, m, _ns in read_messages(bag, [ODOMETRY])]
    return (np.array([e.stamp_s for e in rows], float),
            np.array([e.position_m for e in rows], float).reshape(-1, 3))


def compare(flight: Path, replay: Path, t0_s: float = -math.inf,
            t1_s: float = math.inf) -> Comparison:
    """The flight's /state/odometry positions less the replay's, over [t0_s, t1_s)."""
    return position_difference(*odometry_positions(flight), *odometry_positions(replay),
                               t0_s, t1_s)


def _stamps(bag: Path, topic: str) -> set[int]:
    from uav_corridor.bag.reader import BagReader
    from uav_corridor.bag.writer import header_stamp_ns

    return {header_stamp_ns(raw.data) for raw in BagReader(bag).messages([topic])}


def processed_inputs(flight: Path, out: Path, spacing_s: float = IMAGE_SPACING_S
                     ) -> PlayedInputs:
    """Write the flight's inputs (PLAYED) to the bag `out`, of the images only those its
    vanishing_point_node processed, each played at least `spacing_s` of bag time after the
    previous one."""
    from uav_corridor.bag.reader import BagReader
    from uav_corridor.bag.writer import BagWriter, header_stamp_ns

    processed = _stamps(flight, SEGMENTS)
    if not processed:
        raise ReplayError(f"{flight} has no {SEGMENTS}: the flight's vision processed nothing")
    spacing_ns = round(spacing_s * 1e9)
    stamps: collections.Counter[int] = collections.Counter()
    last_image_ns = -(1 << 62)
    pending: list[tuple[int, int, Any]] = []  # (log time played, order, message): a heap
    with BagWriter(out) as writer:
        for order, raw in enumerate(BagReader(flight).messages(PLAYED)):
            while pending and pending[0][0] <= raw.log_time_ns:  # later ones come after it
                _write(writer, *heapq.heappop(pending)[::2])
            log_ns = raw.log_time_ns
            if raw.topic == IMAGES:
                stamp_ns = header_stamp_ns(raw.data)
                if stamp_ns not in processed:
                    continue
                stamps[stamp_ns] += 1
                log_ns = last_image_ns = max(log_ns, last_image_ns + spacing_ns)
            heapq.heappush(pending, (log_ns, order, raw))
        while pending:
            _write(writer, *heapq.heappop(pending)[::2])
    return PlayedInputs(sum(stamps.values()), len(stamps),
                        sum(1 for n in stamps.values() if n > 1), len(processed - set(stamps)))


def _write(writer: Any, log_ns: int, raw: Any) -> None:
    writer.add_topic(raw.topic, raw.channel.type_name, raw.channel.offered_qos_profiles,
                     raw.channel.type_hash or None)
    writer.write(raw.topic, raw.data, log_ns, raw.publish_time_ns)


def estimation_graph(flight_dir: Path, out_dir: Path) -> GraphSpec:
    """The flight's vision nodes and observer with its parameter files, and a recorder."""
    logs = Path(flight_dir) / "logs"
    nodes = []
    for name in NODES:
        params = logs / f"{name}.params.yaml"
        if not params.is_file():
            raise ReplayError(f"the flight has no {params.name} in {logs}")
        nodes.append(NodeEntry(name, name, params_files=(params,)))
    nodes.append(NodeEntry("bag_recorder", "bag_recorder", parameters={
        "output": str(out_dir / "replay"), "topics": list(RECORDED), "all_topics": False,
        "exclude_regex": "",
        # its discovery timer must run before /clock does (the header stamps are compared)
        "use_sim_time": False}))
    return GraphSpec("replay", tuple(nodes), use_sim_time=True)


def player_graph(inputs: Path, rate: float) -> GraphSpec:
    return GraphSpec("replay_player", (NodeEntry("bag_player", "bag_player", parameters={
        "bag_path": str(inputs), "rate": rate, "clock_period_s": CLOCK_PERIOD_S,
        "delay_s": 1.0, "exit_when_done": True}, required=False),), use_sim_time=True)


def _failure(runner: GraphRunner, events: list[NodeEvent]) -> str:
    for event in events:
        if event.kind == "failed" or (event.kind == "exited" and event.exit_code):
            log = "\n".join(tail(runner.run_of(event.name).log_path, 8))
            return f"{event.name} exited with code {event.exit_code}:\n{log}"
    return ""


@contextlib.contextmanager
def _probe(env: dict[str, str]) -> Iterator[Any]:
    """An in-process node in the replay's DDS domain (`env`), with its executor."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    context = rclpy.context.Context()
    saved = {k: os.environ.get(k) for k in env}
    os.environ.update(env)  # rmw reads the domain and discovery range at init
    try:
        rclpy.init(context=context, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value
    node = Node("replay_probe", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        yield node, executor
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def _wait_subscribed(probe: Any, nodes: GraphRunner, ready: dict[str, int],
                     timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while not all(probe.count_subscribers(t) >= n for t, n in ready.items()):
        if failure := _failure(nodes, nodes.poll()):
            raise ReplayError(failure)
        if time.monotonic() > deadline:
            missing = [t for t, n in ready.items() if probe.count_subscribers(t) < n]
            raise ReplayError(f"the replayed nodes did not subscribe to {', '.join(missing)} "
                              f"within {timeout_s:g} s (logs: {nodes.log_dir})")
        time.sleep(0.2)


def replay_estimate(flight_dir: Path, out_dir: Path, rate: float = 0.25,
                    timeout_s: float = 1800.0) -> ReplayRun:
    """Replay the flight of `flight_dir` into `out_dir` (inputs.mcap, replay/, logs/)."""
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import PointCloud2

    from uav_corridor.ros import qos
    from uav_corridor.util.ros_domain import isolate_ros_domain

    if rate <= 0:
        raise ReplayError(f"rate {rate:g} must be positive (the vision must keep up)")
    flight = flight_bag(flight_dir)
    out_dir = Path(out_dir)
    if (out_dir / "replay").exists():
        raise ReplayError(f"{out_dir / 'replay'} exists: give another output directory")
    out_dir.mkdir(parents=True, exist_ok=True)
    spec = estimation_graph(flight_dir, out_dir)
    inputs = processed_inputs(flight, out_dir / "inputs.mcap")
    started = time.monotonic()
    env: dict[str, str] = {}
    claim = isolate_ros_domain(env)
    nodes = GraphRunner(spec, out_dir / "logs", environment=env)
    player = GraphRunner(player_graph(out_dir / "inputs.mcap", rate), out_dir / "logs",
                         environment=env)
    heard = [time.monotonic()]  # when the probe last heard an output

    def on_output(_msg: object) -> None:
        heard[0] = time.monotonic()

    try:
        with _probe(env) as (probe, executor):
            probe.create_subscription(Odometry, ODOMETRY, on_output, qos.STATE)
            probe.create_subscription(PointCloud2, SEGMENTS, on_output, qos.STATE)
            nodes.start()
            _wait_subscribed(probe, nodes, {**READY, ODOMETRY: READY[ODOMETRY] + 1,
                                            SEGMENTS: READY[SEGMENTS] + 1}, STARTUP_S)
            player.start()
            deadline = time.monotonic() + timeout_s
            played = False
            while not played or time.monotonic() - heard[0] < SETTLE_S:
                executor.spin_once(timeout_sec=0.1)
                if failure := _failure(nodes, nodes.poll()):
                    raise ReplayError(failure)
                for event in player.poll():
                    if event.kind == "exited":
                        if event.exit_code:
                            raise ReplayError(_failure(player, [event]))
                        played = True
                if time.monotonic() > deadline:
                    raise ReplayError(f"the replay did not end within {timeout_s:g} s")
    finally:
        player.stop()
        nodes.stop()
        claim.release()
    bag = out_dir / "replay"
    if not bag.is_dir():
        raise ReplayError(f"the replay recorded nothing in {out_dir}")
    return ReplayRun(bag, inputs, len(_stamps(bag, SEGMENTS)), time.monotonic() - started)
