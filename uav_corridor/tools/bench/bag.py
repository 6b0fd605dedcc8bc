"""`uav-corridor bench bag`: recording without drops, replay timing, replay speed.

1. record: this process publishes 320x240 bgr8 images at 30 Hz and PoseStamped at 100 Hz
   (best effort, as camera_node and mocap_bridge do) while bag_recorder runs as its own
   process; the bag must hold every published message. Figures: counts, drops, MB/s, the
   recorder's CPU.
2. timing at rate 1: bag_player (a process) plays that bag; this process receives it and
   compares each message's arrival time with its recorded log time, after removing the
   constant transport delay (median). Target: p99 of the timing error <= 5 ms.
3. replay into the vision nodes: a one-minute bag (30 Hz images of the sim's corridor taken
   from bags/corridor_flight.mcap, camera_info, 100 Hz poses) is written, then played at
   rate 0 while vanishing_point_node and corridor_pose_node (processes) consume it.
   Figures: replay speed (bag duration / wall time between the first and the last image
   arriving), frames the vision processed, and the in-process reader (`read_messages`, no
   DDS) as the baseline. Target: >= 10x real time.
4. `--part storage`: this project's MCAP layer against `rosbags` (write/read throughput,
   recovery of killed-recorder files; `tools/bench/bag_storage.py`).
5. `--part recorder-cpu`: part 1 twice, bag_recorder with deserializing subscriptions and
   with raw ones (its default): the recorder's CPU seconds for the same recording.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from dataclasses import dataclass
from itertools import takewhile
from pathlib import Path
from typing import Any

import numpy as np

from uav_corridor.tools.bench.bag_frames import (
    IMAGE_TOPIC,
    INFO_TOPIC,
    POSE_TOPIC,
)
from uav_corridor.tools.bench.bag_frames import camera_source as _camera_source
from uav_corridor.tools.bench.bag_frames import image as _image
from uav_corridor.util.ros_domain import isolate_ros_domain

PARTS = ("all", "storage", "recorder-cpu")
TIMING_TARGET_MS = 5.0
SPEED_TARGET = 10.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--record-s", type=float, default=10.0, help="recording length [s]")
    parser.add_argument("--image-hz", type=float, default=30.0, help="image rate [Hz]")
    parser.add_argument("--pose-hz", type=float, default=100.0, help="pose rate [Hz]")
    parser.add_argument("--bag-s", type=float, default=60.0,
                        help="length of the bag replayed into the vision nodes [s]")
    parser.add_argument("--frames", type=int, default=30,
                        help="camera frames to cycle (from bags/corridor_flight.mcap)")
    parser.add_argument("--skip-vision", action="store_true",
                        help="skip part 3 (replay into the vision nodes)")
    parser.add_argument("--part", choices=PARTS, default="all",
                        help="all = parts 1-3; storage = ours vs rosbags; recorder-cpu = raw "
                             "vs deserializing subscriptions")


@dataclass
class _Ros:
    """A context, an executor and one probe node in this process."""

    context: Any
    executor: Any
    node: Any

    @classmethod
    def start(cls, name: str) -> _Ros:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node

        context = Context()
        rclpy.init(context=context)
        executor = SingleThreadedExecutor(context=context)
        node = Node(name, context=context)
        executor.add_node(node)
        return cls(context, executor, node)

    def spin_until(self, predicate: Any, timeout_s: float) -> bool:
        from uav_corridor.ros.testing import spin_until

        return spin_until(self.executor, predicate, timeout_s, step_s=0.001)

    def close(self) -> None:
        import rclpy

        self.executor.remove_node(self.node)
        self.node.destroy_node()
        self.executor.shutdown()
        rclpy.try_shutdown(context=self.context)


def _pct(values: np.ndarray, unit: str = "ms") -> str:
    if not len(values):
        return "no samples"
    p50, p99 = np.percentile(values, [50, 99])
    return f"median {p50:7.3f} {unit}   p99 {p99:7.3f} {unit}   max {np.max(values):7.3f} {unit}"


# --- 1. record ---------------------------------------------------------------------------------

def _record(tmp: Path, args: argparse.Namespace, frames: list[np.ndarray],
            label: str = "1. record", recorder_params: tuple[str, ...] = ()) -> Path:
    import psutil

    from uav_corridor.bag.reader import BagReader
    from uav_corridor.ros import qos
    from uav_corridor.ros.testing import NodeProcess
    from uav_corridor.tools.samples.messages import pose_message

    bag = tmp / f"recorded{len(list(tmp.glob('recorded*')))}"
    proc = NodeProcess("bag_recorder", ["-p", f"output:={bag}", "-p",
                                        f"regex:=^({IMAGE_TOPIC}|{POSE_TOPIC})$",
                                        "-p", "discovery_period_s:=0.1", *recorder_params],
                       log_dir=tmp)
    ros = _Ros.start("bench_bag_source")
    images = ros.node.create_publisher(type(_image(frames[0], 0)), IMAGE_TOPIC,
                                       qos.SENSOR_DATA)
    poses = ros.node.create_publisher(type(pose_message(0, 0)), POSE_TOPIC, qos.MOCAP)
    try:
        if not ros.spin_until(lambda: images.get_subscription_count()
                              and poses.get_subscription_count(), 60):
            raise RuntimeError(f"bag_recorder never subscribed:\n{proc.output()[-1500:]}")
        # the publisher has matched the recorder; give the recorder's side of the discovery
        # a moment too (best-effort samples from a writer it does not know yet are dropped)
        ros.spin_until(lambda: False, 1.0)
        cpu0 = psutil.Process(proc.proc.pid).cpu_times()
        counts = {IMAGE_TOPIC: 0, POSE_TOPIC: 0}
        published: dict[str, list[int]] = {IMAGE_TOPIC: [], POSE_TOPIC: []}
        periods = {IMAGE_TOPIC: 1 / args.image_hz, POSE_TOPIC: 1 / args.pose_hz}
        start = time.monotonic()
        while True:
            topic = min(counts, key=lambda t: counts[t] * periods[t])
            due = start + counts[topic] * periods[topic]
            if due - start >= args.record_s:
                break
            if due > time.monotonic():
                time.sleep(due - time.monotonic())
            t_ns = time.time_ns()
            published[topic].append(t_ns)
            if topic == IMAGE_TOPIC:
                images.publish(_image(frames[counts[topic] % len(frames)], t_ns))
            else:
                poses.publish(pose_message(counts[topic], t_ns))
            counts[topic] += 1
        elapsed = time.monotonic() - start
        ros.spin_until(lambda: False, 1.5)
        cpu1 = psutil.Process(proc.proc.pid).cpu_times()
    finally:
        ros.close()
        code = proc.stop(grace_s=20)
    summary = BagReader(bag).summary()
    recorded = {t.name: t.message_count for t in summary.topics}
    cpu_s = (cpu1.user + cpu1.system) - (cpu0.user + cpu0.system)
    message_mb = sum(len(r.data) for r in BagReader(bag).messages()) / 1e6
    print(f"{label} {elapsed:.1f} s: bag_recorder (exit {code}), "
          f"{message_mb / elapsed:.1f} MB/s of messages, "
          f"{summary.size_bytes / 1e6 / elapsed:.1f} MB/s to disk "
          f"({', '.join(summary.compression)}), recorder CPU {100 * cpu_s / (elapsed + 1.5):.0f}%"
          f" ({cpu_s:.2f} CPU s)")
    stamps: dict[str, list[int]] = {topic: [] for topic in counts}
    for raw in BagReader(bag).messages(list(counts)):  # not the camera mount's /tf_static
        stamps[raw.topic].append(raw.publish_time_ns)
    for topic, sent in counts.items():
        got = recorded.get(topic, 0)
        lost = _lost_positions(published[topic], stamps[topic])
        print(f"   {topic:<20} published {sent:5d} ({sent / elapsed:6.1f} Hz)  recorded "
              f"{got:5d}  dropped {sent - got:3d}  {'ok' if got == sent else 'DROPS ' + lost}")
    wrote = [line for line in proc.log_path.read_text().splitlines() if "received" in line]
    if wrote:  # tells drops in the middleware (best effort) from drops in the recorder
        print(f"   recorder: {wrote[-1].split('wrote ', 1)[-1]}")
    if summary.problems:
        print(f"   bag problems: {'; '.join(summary.problems)}")
    return bag


def _lost_positions(sent: list[int], got: list[int]) -> str:
    """Where the lost messages were: "first 3, 2 in the middle, last 1"."""
    have = set(got)
    lost = [i for i, t in enumerate(sent) if t not in have]
    head = sum(1 for _ in takewhile(lambda p: p[0] == p[1], enumerate(lost)))
    tail = sum(1 for _ in takewhile(lambda p: p[0] == p[1], zip(
        reversed(lost[head:]), range(len(sent) - 1, -1, -1), strict=False)))
    return f"(first {head}, {len(lost) - head - tail} in the middle, last {tail})"


# --- 2. timing at rate 1 -----------------------------------------------------------------------

def _timing(tmp: Path, bag: Path) -> None:
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from uav_corridor.bag.definitions import message_class
    from uav_corridor.bag.reader import BagReader
    from uav_corridor.bag.writer import header_stamp_ns
    from uav_corridor.ros.testing import NodeProcess

    logs = {(raw.topic, raw.publish_time_ns): raw.log_time_ns
            for raw in BagReader(bag).messages()}
    ros = _Ros.start("bench_bag_timing")
    arrivals: list[tuple[int, int]] = []  # (arrival wall ns, log ns)

    def on_message(topic: str) -> Any:
        def callback(data: bytes) -> None:
            log_ns = logs.get((topic, header_stamp_ns(data) or -1))
            if log_ns is not None:
                arrivals.append((time.time_ns(), log_ns))
        return callback

    best_effort = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)
    for topic, type_name in ((IMAGE_TOPIC, "sensor_msgs/msg/Image"),
                             (POSE_TOPIC, "geometry_msgs/msg/PoseStamped")):
        ros.node.create_subscription(message_class(type_name), topic, on_message(topic),
                                     best_effort, raw=True)
    proc = NodeProcess("bag_player", ["-p", f"bag_path:={bag}", "-p", "delay_s:=2.0"],
                       log_dir=tmp)
    try:
        ros.spin_until(lambda: not proc.alive(), 600)
        ros.spin_until(lambda: False, 0.5)
    finally:
        ros.close()
        proc.stop()
    if len(arrivals) < 2:
        print(f"2. timing at rate 1: nothing received\n{proc.log_path.read_text()[-1500:]}")
        return
    arr = np.array(arrivals, dtype=np.int64)
    delay_ns = arr[:, 0] - arr[:, 1]
    error_ms = np.abs(delay_ns - np.median(delay_ns)) * 1e-6
    p99 = float(np.percentile(error_ms, 99))
    print(f"2. timing at rate 1 ({len(arr)} of {len(logs)} messages received, load average "
          f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores): |arrival - recorded time - "
          "median delay|")
    print(f"   {_pct(error_ms)}   target p99 <= {TIMING_TARGET_MS:.0f} ms  "
          f"{'ok' if p99 <= TIMING_TARGET_MS else 'OVER'}")
    played = [line for line in proc.log_path.read_text().splitlines() if "played" in line]
    if played:
        print(f"   player side: {played[-1].split('played', 1)[1].strip()}")


# --- 3. replay into the vision nodes -------------------------------------------------------------

def _minute_bag(tmp: Path, seconds: float, frames: list[np.ndarray], info: Any) -> Path:
    from uav_corridor.bag.writer import BagWriter
    from uav_corridor.tools.samples.messages import pose_message, stamp

    path = tmp / "minute.mcap"
    t0 = time.time_ns()
    start = time.perf_counter()
    events = sorted([(round(k * 1e9 / 30), 0, k) for k in range(round(seconds * 30))]
                    + [(j * 10_000_000, 1, j) for j in range(round(seconds * 100))])
    with BagWriter(path) as writer:
        for offset_ns, kind, index in events:
            t_ns = t0 + offset_ns
            if kind == 1:
                writer.write_message(POSE_TOPIC, pose_message(index, t_ns), t_ns)
                continue
            info.header.stamp = stamp(t_ns)
            writer.write_message(INFO_TOPIC, info, t_ns)
            writer.write_message(IMAGE_TOPIC, _image(frames[index % len(frames)], t_ns), t_ns)
    print(f"3. one-minute bag written in {time.perf_counter() - start:.1f} s "
          f"({path.stat().st_size / 1e6:.1f} MB)")
    return path


def _baseline(path: Path, seconds: float) -> None:
    from uav_corridor.bag.reader import read_messages

    start = time.perf_counter()
    n = sum(1 for _ in read_messages(path))
    elapsed = time.perf_counter() - start
    print(f"   baseline: in-process reader (read_messages, deserialized, no DDS): {n} messages "
          f"in {elapsed:.2f} s = {seconds / elapsed:.1f}x real time")


class _VisionProbe:
    """Times the replayed images and counts what the vision nodes publish."""

    def __init__(self, ros: _Ros) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import PoseStamped, QuaternionStamped
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import Image

        from uav_corridor.ros import qos, topics

        self.images: list[float] = []
        self.rotations: list[float] = []
        self.poses: list[float] = []
        self.nodes: set[str] = set()
        node = ros.node
        node.create_subscription(Image, IMAGE_TOPIC, lambda _: self.images.append(
            time.monotonic()), QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT),
            raw=True)
        node.create_subscription(QuaternionStamped, topics.ROTATION,
                                 lambda _: self.rotations.append(time.monotonic()), qos.STATE)
        node.create_subscription(PoseStamped, topics.CORRIDOR_POSE,
                                 lambda _: self.poses.append(time.monotonic()), qos.STATE)
        node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, lambda m: self.nodes.update(
            s.name for s in m.status), qos.DIAGNOSTICS)


def _vision(tmp: Path, path: Path, seconds: float) -> None:
    from uav_corridor.ros.testing import NodeProcess
    from uav_corridor.util.paths import config_file

    vision = [NodeProcess(name, ["--params-file", str(config_file(f"{name}.yaml")),
                                 *(["-p", "debug_image_rate_hz:=0.0"]
                                   if name == "vanishing_point_node" else [])], log_dir=tmp)
              for name in ("vanishing_point_node", "corridor_pose_node")]
    ros = _Ros.start("bench_bag_vision")
    probe = _VisionProbe(ros)
    player = None
    try:
        if not ros.spin_until(lambda: {"vanishing_point_node", "corridor_pose_node"}
                              <= probe.nodes, 90):
            raise RuntimeError("the vision nodes did not start:\n" + "\n".join(
                p.output()[-800:] for p in vision))
        player = NodeProcess("bag_player", ["-p", f"bag_path:={path}", "-p", "rate:=0.0",
                                            "-p", "delay_s:=2.0"], log_dir=tmp)
        ros.spin_until(lambda: not player.alive(), 600)
        ros.spin_until(lambda: False, 2.0)  # let the vision finish its last frames
    finally:
        ros.close()
        for proc in [*vision, *([player] if player else [])]:
            proc.stop()
    if len(probe.images) < 2:
        print("   replay: no images received")
        return
    replay_s = probe.images[-1] - probe.images[0]
    speed = seconds / replay_s
    n_images = round(seconds * 30)
    print(f"   replay at rate 0 into vanishing_point_node + corridor_pose_node: "
          f"{len(probe.images)}/{n_images} images in {replay_s:.2f} s = {speed:.1f}x real "
          f"time  target >= {SPEED_TARGET:.0f}x  {'ok' if speed >= SPEED_TARGET else 'UNDER'}")
    busy_s = (probe.rotations[-1] - probe.images[0]) if probe.rotations else float("nan")
    print(f"   vision processed {len(probe.rotations)} frames ({len(probe.poses)} corridor "
          f"poses) = {len(probe.rotations) / n_images:.0%} of the frames, "
          f"{len(probe.rotations) / busy_s:.0f} frames/s while the replay ran "
          f"(newest-frame-only inputs drop what they cannot keep up with)")


def run(args: argparse.Namespace) -> int:
    from uav_corridor.tools.errors import UsageError

    if min(args.record_s, args.image_hz, args.pose_hz, args.bag_s, args.frames) <= 0:
        raise UsageError("durations, rates and --frames must be > 0")
    _claim = isolate_ros_domain()  # a DDS domain of this run only, held until it returns
    with tempfile.TemporaryDirectory(prefix="bench_bag_") as tmp_dir:
        tmp = Path(tmp_dir)
        frames, info = _camera_source(args.frames)
        try:
            if args.part == "storage":
                from uav_corridor.tools.bench.bag_storage import compare

                compare(tmp, args.bag_s, frames, info, _image)
                return 0
            if args.part == "recorder-cpu":
                for raw in (False, True):
                    _record(tmp, args, frames, f"5. record, raw_subscriptions {raw}:",
                            ("-p", f"raw_subscriptions:={str(raw).lower()}"))
                return 0
            bag = _record(tmp, args, frames)
            _timing(tmp, bag)
            minute = _minute_bag(tmp, args.bag_s, frames, info)
            _baseline(minute, args.bag_s)
            if args.skip_vision:
                return 0
            _vision(tmp, minute, args.bag_s)
        except RuntimeError as exc:
            raise UsageError(str(exc)) from None
    return 0
