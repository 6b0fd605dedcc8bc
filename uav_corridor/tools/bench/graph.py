"""`uav-corridor bench graph`: image stamp -> corridor pose latency through the vision graph.

camera_node (playing a directory of synthetic 320x240 corridor frames at the given rate),
vanishing_point_node and corridor_pose_node run as three separate processes, as in the lab;
this process subscribes /vision/rotation and /vision/corridor_pose and measures, per message,
receive time - image header stamp (both the system clock). Baseline of the same run: the
vision library alone (`CorridorEstimator.estimate`) on the same frames in this process.

Targets (issue 5): pose latency p99 <= 10 ms at 30 Hz; no backlog at 60 Hz: the median
latency of the last quarter of the run exceeds that of the first quarter by less than one
frame period (a queue that grew by one frame would add a period), and the pose rate keeps up
with the camera.
"""

from __future__ import annotations

import argparse
import contextlib
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from uav_corridor.util.ros_domain import isolate_ros_domain

TARGET_P99_MS = 10.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--rates", type=float, nargs="+", default=[30.0, 60.0],
                        help="camera rates to run [Hz]")
    parser.add_argument("--seconds", type=float, default=10.0,
                        help="measured duration per rate [s]")
    parser.add_argument("--warmup-s", type=float, default=2.0,
                        help="discarded start of each run [s]")
    parser.add_argument("--frames", type=int, default=6, help="synthetic frames to cycle")
    parser.add_argument("--noise", default="low", choices=("none", "low", "moderate", "high"))
    parser.add_argument("--encoding", default="bgr8", choices=("bgr8", "mono8"),
                        help="camera_node output.encoding (mono8 moves a third of the bytes)")


@dataclass(frozen=True)
class RunFigures:
    rate_hz: float
    pose_ms: np.ndarray
    rotation_ms: np.ndarray
    pose_times_s: np.ndarray
    camera_hz: float
    vp_processed_hz: float
    vp_dropped_hz: float
    poses: int
    seconds: float
    stages: dict[str, dict[str, str]]


def _percentiles(values: np.ndarray) -> str:
    if not len(values):
        return "no samples"
    p50, p99 = np.percentile(values, [50, 99])
    return f"median {p50:7.2f} ms   p99 {p99:7.2f} ms"


def _baseline_ms(paths: list[Path], camera: Any, repeats: int) -> np.ndarray:
    """The library alone on the same frames (both stages), in this process."""
    import cv2

    from uav_corridor.vision import CorridorEstimator

    estimator = CorridorEstimator(camera)
    images = [cv2.imread(str(path), cv2.IMREAD_COLOR) for path in paths]
    out = []
    for _ in range(repeats):
        for image in images:
            t0 = time.perf_counter()
            estimator.estimate(image)
            out.append((time.perf_counter() - t0) * 1e3)
    return np.array(out)


class _Probe:
    """The measuring node: pose and rotation latencies, the nodes' diagnostics counters."""

    def __init__(self, context: Any) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import PoseStamped, QuaternionStamped
        from rclpy.node import Node

        from uav_corridor.ros import qos, topics

        self.node = Node("bench_graph_probe", context=context)
        self.recording = False
        self.got_pose = False
        self.pose: list[tuple[float, float]] = []
        self.rotation: list[float] = []
        self.counters: dict[str, dict[str, int]] = {}
        self.values: dict[str, dict[str, str]] = {}
        self.stamps_s: dict[str, float] = {}
        self.node.create_subscription(PoseStamped, topics.CORRIDOR_POSE, self._on_pose,
                                      qos.STATE)
        self.node.create_subscription(QuaternionStamped, topics.ROTATION, self._on_rotation,
                                      qos.STATE)
        self.node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self._on_diag,
                                      qos.DIAGNOSTICS)

    def _latency_ms(self, msg: Any) -> tuple[float, float]:
        now_ns = self.node.get_clock().now().nanoseconds
        stamp_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        return (now_ns - stamp_ns) * 1e-6, now_ns * 1e-9

    def _on_pose(self, msg: Any) -> None:
        if self.recording:
            self.pose.append(self._latency_ms(msg))
        self.got_pose = True

    def _on_rotation(self, msg: Any) -> None:
        if self.recording:
            self.rotation.append(self._latency_ms(msg)[0])

    def _on_diag(self, msg: Any) -> None:
        stamp_s = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        for status in msg.status:
            counts = {}
            for kv in status.values:
                if kv.key.endswith(" count"):
                    with contextlib.suppress(ValueError):
                        counts[kv.key[:-len(" count")]] = int(kv.value)
            self.counters[status.name] = counts
            self.values[status.name] = {kv.key: kv.value for kv in status.values}
            self.stamps_s[status.name] = stamp_s

    def snapshot(self, node: str, key: str) -> tuple[float, int]:
        """(diagnostics stamp, counter) of the newest diagnostics of a node."""
        return self.stamps_s.get(node, 0.0), self.counters.get(node, {}).get(key, 0)


def _run_rate(directory: Path, rate_hz: float, encoding: str, seconds: float,
              warmup_s: float, log_dir: Path) -> RunFigures:
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    from uav_corridor.ros.testing import NodeProcess, spin_for, spin_until
    from uav_corridor.util.paths import config_file

    procs = [NodeProcess("camera_node", ["--params-file", str(config_file("camera_node.yaml")),
                                         "-p", f"source:={directory}",
                                         "-p", f"rate_hz:={rate_hz}",
                                         "-p", f"output.encoding:={encoding}"],
                         log_dir=log_dir),
             NodeProcess("vanishing_point_node", [
                 "--params-file", str(config_file("vanishing_point_node.yaml"))],
                 log_dir=log_dir),
             NodeProcess("corridor_pose_node", [
                 "--params-file", str(config_file("corridor_pose_node.yaml")),
                 # the frames are unrelated poses cycling: no temporal gate (issue 14)
                 "-p", "tracking.enabled:=false"],
                 log_dir=log_dir)]
    context = Context()
    rclpy.init(context=context)
    executor = SingleThreadedExecutor(context=context)
    probe = _Probe(context)
    executor.add_node(probe.node)
    try:
        def ready() -> bool:  # poses flow and every node's diagnostics have been heard
            return probe.got_pose and all(p.node in probe.counters for p in procs)

        if not spin_until(executor, ready, 90.0):
            logs = "\n".join(f"--- {p.node}:\n{p.output()[-1500:]}" for p in procs)
            raise RuntimeError(f"no pose from the graph within 90 s\n{logs}")
        spin_for(executor, warmup_s)
        keys = (("camera_node", "published"), ("vanishing_point_node", "processed"),
                ("vanishing_point_node", "dropped"))
        start = {key: probe.snapshot(*key) for key in keys}
        probe.recording = True
        t0 = time.monotonic()
        spin_for(executor, seconds, step_s=0.001)
        probe.recording = False
        elapsed = time.monotonic() - t0
        end = {key: probe.snapshot(*key) for key in keys}
        # counts per second between two diagnostics messages of each node
        per_s = {key: (end[key][1] - start[key][1]) / max(end[key][0] - start[key][0], 1e-9)
                 for key in keys}
        stages = {node: {k: v for k, v in probe.values.get(node, {}).items()
                         if "latency_ms" in k or "compute_ms" in k}
                  for node in ("camera_node", "vanishing_point_node", "corridor_pose_node")}
    finally:
        executor.remove_node(probe.node)
        probe.node.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown(context=context)
        for proc in procs:
            proc.stop()
    pose = np.array(probe.pose).reshape(-1, 2)
    return RunFigures(rate_hz, pose[:, 0], np.array(probe.rotation), pose[:, 1],
                      per_s[keys[0]], per_s[keys[1]], per_s[keys[2]], len(pose), elapsed,
                      stages)


def backlog_ms(figures: RunFigures) -> float:
    """Median latency of the last quarter minus that of the first quarter of the run."""
    n = len(figures.pose_ms)
    if n < 8:
        return float("nan")
    q = n // 4
    return float(np.median(figures.pose_ms[-q:]) - np.median(figures.pose_ms[:q]))


def _report(figures: RunFigures) -> list[str]:
    s = figures.seconds
    growth = backlog_ms(figures)
    p99 = float(np.percentile(figures.pose_ms, 99)) if len(figures.pose_ms) else float("inf")
    lines = [f"camera {figures.rate_hz:.0f} Hz, {s:.1f} s: camera published "
             f"{figures.camera_hz:.1f} Hz, vanishing_point_node processed "
             f"{figures.vp_processed_hz:.1f} Hz (dropped {figures.vp_dropped_hz:.1f} Hz), "
             f"poses {figures.poses / s:.1f} Hz"]
    for node, values in figures.stages.items():
        text = ", ".join(f"{k} {v} ms" for k, v in sorted(values.items()))
        lines.append(f"  {node} (its own window, stamp -> its output): {text}")
    lines += [
             f"  stamp -> rotation (2 hops)      {_percentiles(figures.rotation_ms)}",
             f"  stamp -> pose (3 hops)          {_percentiles(figures.pose_ms)}   "
             f"target p99 <= {TARGET_P99_MS:.0f} ms  "
             f"{'ok' if p99 <= TARGET_P99_MS else 'OVER'}"]
    period_ms = 1e3 / figures.rate_hz
    backlog = not growth < period_ms  # a queue grown by one frame adds one period
    lines.append(f"  latency growth (last - first quarter median) {growth:+.2f} ms, frame "
                 f"period {period_ms:.1f} ms: {'BACKLOG' if backlog else 'no backlog'}")
    return lines


def run(args: argparse.Namespace) -> int:
    from uav_corridor.camera.synthetic_sequence import write_sequence
    from uav_corridor.common.camera_model import CameraModel
    from uav_corridor.tools.errors import UsageError
    from uav_corridor.util.paths import config_file
    from uav_corridor.vision.validation import random_cases

    if args.frames < 1 or args.seconds <= 0:
        raise UsageError("--frames must be >= 1 and --seconds > 0")
    _claim = isolate_ros_domain()  # never a running graph's domain; held until it returns
    with tempfile.TemporaryDirectory(prefix="bench_graph_") as tmp:
        directory = Path(tmp) / "frames"
        camera = CameraModel.load(config_file("camera.yaml"))
        print(f"rendering {args.frames} synthetic {camera.width}x{camera.height} frames "
              f"(noise {args.noise}) ...", flush=True)
        frames = write_sequence(directory, camera,
                                random_cases(args.frames, seed=5, noise=args.noise))
        base = _baseline_ms([f.path for f in frames], camera, repeats=20)
        print(f"baseline: library alone, both stages, in-process  {_percentiles(base)}")
        for rate in args.rates:
            try:
                figures = _run_rate(directory, rate, args.encoding, args.seconds,
                                    args.warmup_s, Path(tmp))
            except RuntimeError as exc:
                raise UsageError(str(exc)) from None
            for line in _report(figures):
                print(line)
            if len(figures.pose_ms):
                ratio = np.median(figures.pose_ms) / np.median(base)
                print(f"  pose latency / baseline (medians) {ratio:.2f}x")
    return 0

