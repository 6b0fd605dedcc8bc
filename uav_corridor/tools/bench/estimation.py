"""`uav-corridor bench estimation`: mocap packet -> odometry cost and latency, and accuracy.

1. processing: per Vicon datagram, what mocap_bridge and velocity_observer compute, in
   one process without ROS transport: `MocapStream.ingest` (decode, checks, frame mapping),
   PoseStamped out and back in (the two nodes' conversions), `VelocityEstimator.add_pose`,
   Odometry out; for each estimator, with and without the command input (200 Hz Joy
   conversion + `add_command`). Baseline of the same run: `protocols.vicon.decode` alone.
2. end to end: mocap_bridge and velocity_observer as two processes, as in the lab; this
   process sends the datagrams at 100 Hz and subscribes /state/odometry; latency = receive
   time - odometry stamp (= the bridge's arrival time, latency_s 0, same system clock), an
   upper bound of arrival -> publish.
3. accuracy (--accuracy): the docs' velocity RMS table (synthetic, sim-free, EuRoC).

Targets (issue 6): processing p99 <= 0.5 ms; arrival -> odometry p99 <= 2 ms.
"""

from __future__ import annotations

import argparse
import os
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np

from uav_corridor.estimation import trajectories as tr
from uav_corridor.estimation.euroc import PoseSeries
from uav_corridor.tools.replay_mocap import datagram
from uav_corridor.util.ros_domain import isolate_ros_domain

TARGET_PROCESS_MS = 0.5
TARGET_E2E_MS = 2.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--packets", type=int, default=5000, help="datagrams to time in-process")
    parser.add_argument("--seconds", type=float, default=10.0,
                        help="end-to-end run at 100 Hz (0 = skip)")
    parser.add_argument("--accuracy", action="store_true",
                        help="also print the velocity accuracy table")


def _poses(n: int) -> PoseSeries:
    """n poses of the real EuRoC flight when the shared data is here, else synthetic."""
    from uav_corridor.estimation.euroc import load_vicon, sequence_dir
    from uav_corridor.util.paths import DataNotFoundError

    try:
        series = load_vicon(sequence_dir() / "vicon0" / "data.csv")
        return PoseSeries(series.t_ns[:n], series.position_m[:n], series.orientation_xyzw[:n])
    except DataNotFoundError:
        t = tr.sample_times(n / 100.0)
        truth = tr.sinusoid_truth(t)
        m = tr.measurements(truth)
        return PoseSeries((t * 1e9).astype(np.int64), np.array([p.position_m for p in m]),
                          np.array([p.orientation_xyzw for p in m]))


def _line(name: str, samples_ms: np.ndarray, target_ms: float | None = None,
          baseline_ms: float | None = None) -> str:
    p50, p99 = np.percentile(samples_ms, [50, 99])
    text = f"{name:<46} median {p50:7.3f} ms   p99 {p99:7.3f} ms"
    if baseline_ms:
        text += f"   x{p50 / baseline_ms:5.1f} decode"
    if target_ms is not None:
        text += f"   target p99 <= {target_ms} ms  {'ok' if p99 <= target_ms else 'OVER'}"
    return text + f"  (n={len(samples_ms)})"


def bench_processing(series: PoseSeries, use_command: bool, **estimator: Any
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Per-datagram wall and CPU (this thread) time (ms) of bridge stream + conversions +
    estimator + odometry; CPU time leaves out the time other processes held the core."""
    from uav_corridor.common.command import AttitudeThrustCommand
    from uav_corridor.estimation.estimator import EstimatorConfig, VelocityEstimator
    from uav_corridor.estimation.known_input import KnownInputConfig
    from uav_corridor.mocap.stream import MocapStream
    from uav_corridor.ros.conversions.command import command_to_joy, joy_to_command
    from uav_corridor.ros.conversions.odometry import estimate_to_odometry
    from uav_corridor.ros.conversions.pose import measurement_to_pose, pose_to_measurement

    stream = MocapStream()
    est = VelocityEstimator(EstimatorConfig(command=KnownInputConfig(enabled=use_command),
                                            **estimator))
    packets = [datagram(series, i, i + 1, "uav") for i in range(len(series))]
    t_s = series.t_s - series.t_s[0]
    joy = command_to_joy(AttitudeThrustCommand(0.0, 0.02, -0.01, 0.0, 0.5, True))
    wall, cpu = np.empty(len(packets)), np.empty(len(packets))
    for i, data in enumerate(packets):
        start, start_cpu = time.perf_counter(), time.thread_time()
        if use_command:  # two commands per pose at 200 Hz
            for k in (0, 1):
                est.add_command(joy_to_command(joy), t_s[i] - 0.005 * k)
        for pose in stream.ingest(data, "127.0.0.1", float(t_s[i])):
            m = pose_to_measurement(measurement_to_pose(pose.measurement, "world"))
            step = est.add_pose(m)
            if step.estimate is not None:
                estimate_to_odometry(step.estimate, "world", "base_link")
        wall[i] = (time.perf_counter() - start) * 1e3
        cpu[i] = (time.thread_time() - start_cpu) * 1e3
    return wall, cpu


def bench_decode(series: PoseSeries) -> np.ndarray:
    from uav_corridor.protocols import vicon

    packets = [datagram(series, i, i + 1, "uav") for i in range(len(series))]
    out = np.empty(len(packets))
    for i, data in enumerate(packets):
        start = time.perf_counter()
        vicon.decode(data)
        out[i] = (time.perf_counter() - start) * 1e3
    return out


def bench_end_to_end(series: PoseSeries, seconds: float) -> tuple[np.ndarray, str]:
    """Send at 100 Hz to mocap_bridge; (latencies ms, note) of the odometry received."""
    import rclpy
    from nav_msgs.msg import Odometry
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    from uav_corridor.ros import qos, topics
    from uav_corridor.ros.conversions.stamps import stamp_to_s
    from uav_corridor.ros.testing import NodeProcess
    from uav_corridor.util.net import free_udp_port

    latencies: list[float] = []
    domain = isolate_ros_domain()  # inherited by the two node processes; held until the end
    port = free_udp_port()
    procs = [NodeProcess("mocap_bridge", ["-p", f"port:={port}"]),
             NodeProcess("velocity_observer", [])]
    context = Context()
    rclpy.init(context=context, domain_id=domain.domain_id)
    node = rclpy.create_node("bench_estimation", context=context)
    node.create_subscription(
        Odometry, topics.ODOMETRY,
        lambda m: latencies.append((time.time() - stamp_to_s(m.header.stamp)) * 1e3),
        qos.STATE)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    try:
        _send(series, port, lambda: len(latencies) > 20, 30.0)  # wait for the graph
        latencies.clear()
        _send(series, port, lambda: False, seconds)
        time.sleep(0.2)
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        for proc in procs:
            proc.stop()
    return np.array(latencies), ""


def _send(series: PoseSeries, port: int, done: Callable[[], bool], seconds: float) -> None:
    frame = int(time.time() * 100) % 2**31  # fresh frame numbers for every call
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        start = time.monotonic()
        i = 0
        while time.monotonic() - start < seconds and not done():
            sock.sendto(datagram(series, i % len(series), frame + i, "uav"),
                        ("127.0.0.1", port))
            i += 1
            time.sleep(max(0.0, start + i * 0.01 - time.monotonic()))


def accuracy_lines() -> list[str]:
    """Velocity RMS (3D, m/s) of each estimator on the reference cases (docs table)."""
    from uav_corridor.estimation import euroc
    from uav_corridor.estimation.estimator import EstimatorConfig
    from uav_corridor.estimation.evaluate import run_estimator, velocity_rms
    from uav_corridor.estimation.finite_difference import finite_difference_velocity
    from uav_corridor.estimation.kalman import KalmanConfig
    from uav_corridor.estimation.known_input import KnownInputConfig
    from uav_corridor.util.paths import DataNotFoundError

    a_max = KnownInputConfig().max_thrust_accel_m_s2
    rng = np.random.default_rng(5)
    truth = tr.sinusoid_truth(tr.sample_times(20.0, rng=rng))
    poses = tr.measurements(truth, rng=rng)
    dense = tr.sinusoid_truth(np.arange(0.0, 20.1, 0.001))
    commands = tr.synthetic_commands(20.0, a_max, rng=np.random.default_rng(7))
    configs = {"kalman ca": EstimatorConfig(),
               "kalman cv": EstimatorConfig(kalman=KalmanConfig(model="cv")),
               "observer": EstimatorConfig(method="observer")}
    t_fd, v_fd = finite_difference_velocity(truth.t_s, np.array([p.position_m for p in poses]))
    lines = ["velocity RMS 3D [m/s]           synthetic  +command  EuRoC GT+1mm",
             f"{'finite differences':<30} "
             f"{velocity_rms(t_fd, v_fd, dense.t_s, dense.velocity_m_s):9.4f}"]
    try:
        gt = euroc.load_groundtruth(euroc.sequence_dir() / "state_groundtruth_estimate0"
                                    / "data.csv")
        g = gt.every(2)
        noisy = g.position_m + np.random.default_rng(3).normal(0.0, 0.001, g.position_m.shape)
        euroc_poses = PoseSeries(g.t_ns, noisy, g.orientation_xyzw).measurements()
    except DataNotFoundError:
        gt = None
    for name, cfg in configs.items():
        row = []
        for cmds in ((), commands):
            run = run_estimator(replace(cfg, command=replace(cfg.command,
                                                             max_thrust_accel_m_s2=a_max)),
                                poses, cmds)
            row.append(velocity_rms(run.t_s, run.velocity_m_s, dense.t_s, dense.velocity_m_s))
        if gt is not None:
            run = run_estimator(cfg, euroc_poses)
            row.append(velocity_rms(run.t_s, run.velocity_m_s, gt.t_s, gt.velocity_m_s))
        lines.append(f"{name:<30} " + "  ".join(f"{v:9.4f}" for v in row))
    return lines


def run(args: argparse.Namespace) -> int:
    series = _poses(args.packets)
    decode = bench_decode(series)
    baseline = float(np.median(decode))
    load = os.getloadavg()[0]
    print(f"estimation benchmark: {len(series)} datagrams, one tracked object; load average "
          f"{load:.1f} on {os.cpu_count()} cores (wall-time p99 suffers from other processes; "
          f"cpu = this thread's CPU time)")
    print(_line("baseline: vicon.decode", decode))
    cases = [("kalman ca", {}, False), ("kalman ca + command", {}, True),
             ("kalman cv", {"kalman": _kalman("cv")}, False),
             ("observer", {"method": "observer"}, False),
             ("observer + command", {"method": "observer"}, True)]
    for name, kwargs, use_command in cases:
        wall, cpu = bench_processing(series, use_command, **kwargs)
        print(_line(f"bridge + {name} (wall)", wall, TARGET_PROCESS_MS, baseline))
        print(_line(f"bridge + {name} (cpu)", cpu, TARGET_PROCESS_MS, baseline))
    if args.seconds > 0:
        latencies, note = bench_end_to_end(series, args.seconds)
        if note:
            print(note)
        elif latencies.size == 0:
            print("end to end: no odometry received")
            return 1
        else:
            print(_line("UDP arrival -> /state/odometry (2 procs)", latencies, TARGET_E2E_MS))
    if args.accuracy:
        print("\n".join(accuracy_lines()))
    return 0


def _kalman(model: str) -> Any:
    from uav_corridor.estimation.kalman import KalmanConfig

    return KalmanConfig(model=model)
