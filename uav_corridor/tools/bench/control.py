"""`uav-corridor bench control`: controller tick compute time, 200 Hz timer jitter, and
odometry in -> radio frame out latency through the real nodes (in one process).

Targets (issue 7): tick compute p99 <= 0.3 ms; period jitter p99 <= 1 ms at 200 Hz;
odometry -> frame p99 <= 2 ms. Figures are medians and p99 on this machine, now.
"""

from __future__ import annotations

import argparse
import os
import socket
import threading
import time

import numpy as np

TARGETS_MS = {"tick": 0.3, "jitter": 1.0, "latency": 2.0}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--ticks", type=int, default=20000, help="core ticks to time")
    parser.add_argument("--seconds", type=float, default=5.0,
                        help="duration of the timer and latency runs")
    parser.add_argument("--law", choices=("pid", "sliding_mode"), default="pid")


def _line(name: str, samples_ms: np.ndarray, target_ms: float) -> str:
    p50, p99 = np.percentile(samples_ms, [50, 99])
    verdict = "ok" if p99 <= target_ms else "OVER"
    return (f"{name:<34} median {p50:7.3f} ms   p99 {p99:7.3f} ms   target p99 <= "
            f"{target_ms:.1f} ms  {verdict}  (n={len(samples_ms)})")


def bench_tick(ticks: int, law: str) -> np.ndarray:
    """Core tick in hover (law + attitude map + reference sampling), no ROS."""
    from uav_corridor.common.corridor import CorridorGeometry
    from uav_corridor.control.controller import ControllerConfig, PositionController, State

    ctrl = PositionController(ControllerConfig(law=law), CorridorGeometry())
    rng = np.random.default_rng(1)
    state = State.from_arrays(0.0, (0, 0, 0), (0, 0, 0), (0, 0, 0, 1))
    ctrl.update_state(state)
    ctrl.arm(True, 0.0)
    ctrl.takeoff(0.0)
    out = np.empty(ticks)
    for k in range(ticks):
        t = k * 0.005
        noise = rng.normal(0, 0.01, 3)
        ctrl.update_state(State(t, (noise[0], noise[1], 1.0 + noise[2]), (0.0, 0.0, 0.0), 0.0))
        t0 = time.perf_counter()
        ctrl.tick(t)
        out[k] = (time.perf_counter() - t0) * 1e3
    return out


def _ros_context() -> object:
    import rclpy
    from rclpy.context import Context

    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    context = Context()
    rclpy.init(context=context)
    return context


def bench_jitter(seconds: float) -> np.ndarray:
    """The position_controller node's own 200 Hz timer: |period - 5 ms| in wall time."""
    from rclpy.executors import SingleThreadedExecutor

    from uav_corridor.ros.position_controller import PositionControllerNode
    from uav_corridor.ros.testing import node_parameters, spin_for

    context = _ros_context()
    node = PositionControllerNode(context=context,
                                  parameter_overrides=node_parameters("position_controller"))
    stamps: list[float] = []
    tick = node.tick

    def timed_tick() -> None:
        stamps.append(time.perf_counter())
        tick()

    node.destroy_timer(node._timer)
    node._timer = node.create_timer(node._period_s, timed_tick)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        spin_for(executor, seconds, step_s=0.05)
    finally:
        executor.shutdown()
        node.destroy_node()
        context.try_shutdown()  # type: ignore[attr-defined]
    periods = np.diff(stamps) * 1e3
    return np.abs(periods - 5.0)


def bench_latency(seconds: float) -> np.ndarray:
    """Odometry published -> SET_ATTITUDE_TARGET datagram received, through
    position_controller (tick_on_odometry) and radio_bridge (MAVLink), one executor."""
    from nav_msgs.msg import Odometry
    from pymavlink.dialects.v20 import ardupilotmega as mavlink
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from uav_corridor.common.measurements import StateEstimate
    from uav_corridor.ros import qos, topics
    from uav_corridor.ros.conversions.odometry import estimate_to_odometry
    from uav_corridor.ros.position_controller import PositionControllerNode
    from uav_corridor.ros.radio_bridge import RadioBridge
    from uav_corridor.ros.testing import node_parameters, spin_for

    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.settimeout(0.1)
    context = _ros_context()
    ctrl = PositionControllerNode(context=context, parameter_overrides=node_parameters(
        "position_controller", rate_hz=1.0, tick_on_odometry=True))
    bridge = RadioBridge(context=context, parameter_overrides=node_parameters(
        "radio_bridge", protocol="mavlink", mavlink_url=f"udpout:127.0.0.1:{rx.getsockname()[1]}",
        mavlink_failsafe_rate_hz=1.0))
    source = Node("bench_odometry", context=context)
    pub = source.create_publisher(Odometry, topics.ODOMETRY, qos.STATE)
    sent: list[float] = []
    received: list[float] = []
    stop = threading.Event()

    def reader() -> None:
        parser = mavlink.MAVLink(None, 1, 1)
        while not stop.is_set():
            try:
                data = rx.recv(4096)
            except TimeoutError:
                continue
            t = time.perf_counter()
            for msg in parser.parse_buffer(data) or []:
                if msg.get_type() == "SET_ATTITUDE_TARGET":
                    received.append(t)

    def publish() -> None:
        now = ctrl.get_clock().now().nanoseconds * 1e-9
        est = StateEstimate(now, np.array([0.0, 0.0, 1.0]), np.zeros(3),
                            np.array([0.0, 0.0, 0.0, 1.0]), np.eye(3) * 1e-6,
                            np.eye(3) * 1e-4)
        msg = estimate_to_odometry(est, "world", "base_link")
        sent.append(time.perf_counter())
        pub.publish(msg)

    source.create_timer(0.01, publish)  # mocap rate, 100 Hz
    thread = threading.Thread(target=reader, daemon=True)
    thread.start()
    executor = SingleThreadedExecutor(context=context)
    for node in (ctrl, bridge, source):
        executor.add_node(node)
    try:
        spin_for(executor, 1.0, step_s=0.05)  # warm-up
        sent.clear()
        received.clear()
        spin_for(executor, seconds, step_s=0.05)
    finally:
        stop.set()
        thread.join(1.0)
        executor.shutdown()
        for node in (ctrl, bridge, source):
            node.destroy_node()
        context.try_shutdown()  # type: ignore[attr-defined]
        rx.close()
    arrivals = np.array(received)
    out = []
    for t in sent[:-1]:
        i = np.searchsorted(arrivals, t)
        if i < len(arrivals) and arrivals[i] - t < 0.01:
            out.append((arrivals[i] - t) * 1e3)
    return np.array(out)


def run(args: argparse.Namespace) -> int:
    from uav_corridor.tools.errors import UsageError

    if args.ticks < 100 or args.seconds <= 0.5:
        raise UsageError("need --ticks >= 100 and --seconds > 0.5")
    print(f"control benchmark ({os.cpu_count()} CPUs, {args.law} law)")
    print(_line("controller tick compute", bench_tick(args.ticks, args.law), TARGETS_MS["tick"]))
    print(_line("200 Hz timer period jitter", bench_jitter(args.seconds), TARGETS_MS["jitter"]))
    latency = bench_latency(args.seconds)
    if len(latency) == 0:
        raise UsageError("no SET_ATTITUDE_TARGET came back: the latency run failed")
    print(_line("odometry in -> MAVLink frame out", latency, TARGETS_MS["latency"]))
    return 0
