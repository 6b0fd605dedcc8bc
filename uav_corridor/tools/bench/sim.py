"""`uav-corridor bench sim`: physics time per step, full simulator step, real-time factor
without and with the camera, render time per frame.

Targets (issue 4): real-time factor >= 20 without the camera, >= 1.0 with the camera at
30 Hz / 320x240 (rendered in the worker process, lockstep so that every frame is rendered),
physics at 1 kHz. The baseline is PyBullet's bare stepSimulation on the same world, measured
in the same run. The vehicle hovers on a DSM2 stream sent over UDP every 11 ms of simulated
time, as the radio_bridge would. Figures are medians and p99 on this machine, now.
"""

from __future__ import annotations

import argparse
import socket
import time
from dataclasses import replace

import numpy as np

from uav_corridor.sim.config import CameraConfig, RadioConfig, SimConfig
from uav_corridor.sim.simulation import Simulation

TARGET_RTF = {"no camera": 20.0, "camera": 1.0}
DSM_PERIOD_S = 0.011


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seconds", type=float, default=10.0,
                        help="simulated seconds per run (default 10)")
    parser.add_argument("--platform", default="micro_quad", help="platform preset")
    parser.add_argument("--no-camera", action="store_true", help="skip the camera run")


def _us(samples_s: list[float] | np.ndarray) -> str:
    p50, p99 = np.percentile(np.asarray(samples_s) * 1e6, [50, 99])
    return f"median {p50:8.1f} us   p99 {p99:8.1f} us"


class _Stream:
    """DSM2 frames every 11 ms of simulated time through the sim's real socket: arm at zero
    thrust, then hold 1.5 m with a PD on the true height (as a ground station would)."""

    HEIGHT_M = 1.5

    def __init__(self, sim: Simulation) -> None:
        from uav_corridor.common.command import AttitudeThrustCommand
        from uav_corridor.protocols import dsm
        from uav_corridor.protocols.rc import StickMapping

        self.sim = sim
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.addr = ("127.0.0.1", sim.dsm_endpoint.port)
        sticks = StickMapping()

        def frames(thrust: float) -> list[bytes]:
            us = sticks.command_to_us(AttitudeThrustCommand(0, 0, 0, 0, thrust, True))
            counts = {c: dsm.PX4.to_count(v, 11) for c, v in us.items()}
            return dsm.encode_frames(counts, dsm.DsmFormat.DSM2_2048_11MS)

        self._frames = frames
        self.next_s = 0.0

    def pump(self) -> None:
        sim = self.sim
        if sim.time_s + 1e-9 < self.next_s:
            return
        thrust = 0.0
        if self.next_s >= 0.05:
            pos, _, vel, _ = sim.physics.state()
            hover = sim.platform.hover_thrust_fraction
            thrust = hover * (1.0 + 0.8 * (self.HEIGHT_M - pos[2]) - 0.8 * vel[2])
        for frame in self._frames(min(0.9, max(0.0, thrust))):
            self.sock.sendto(frame, self.addr)
        self.next_s += DSM_PERIOD_S

    def close(self) -> None:
        self.sock.close()


def _config(platform: str, vicon_port: int, camera: bool) -> SimConfig:
    base = SimConfig(platform=platform, real_time_factor=0.0, start_position_m=(0, 0, 1.5),
                     radio=RadioConfig(dsm2_port=0, mavlink_port=0))
    return replace(base, vicon=replace(base.vicon, port=vicon_port),
                   camera=replace(CameraConfig(), enabled=camera, lockstep=True, video_port=0))


def bench_physics(sim: Simulation, steps: int) -> tuple[np.ndarray, np.ndarray]:
    """(bare stepSimulation, physics step with the rotor wrench and drag) per step [s]."""
    import pybullet as p

    physics, rotors = sim.physics, sim.rotors
    hover_w = (sim.platform.weight_n / sim.platform.rotor_count
               / sim.platform.thrust_coefficient_n_s2) ** 0.5
    rotors.command([hover_w] * sim.platform.rotor_count)
    bare, full = np.empty(steps), np.empty(steps)
    physics.reset_vehicle((0.0, 0.0, 1.5), (0.0, 0.0, 0.0, 1.0))
    for k in range(steps):
        t0 = time.perf_counter()
        p.stepSimulation(physicsClientId=physics.client)
        bare[k] = time.perf_counter() - t0
        if k % 200 == 0:
            physics.reset_vehicle((0.0, 0.0, 1.5), (0.0, 0.0, 0.0, 1.0))
    from uav_corridor.sim.fastmath import quat_to_matrix

    physics.reset_vehicle((0.0, 0.0, 1.5), (0.0, 0.0, 0.0, 1.0))
    for k in range(steps):
        t0 = time.perf_counter()
        pos, quat, vel, _ = physics.state()
        physics.step(pos, quat_to_matrix(quat), vel, rotors.step())
        full[k] = time.perf_counter() - t0
    rotors.reset()
    return bare, full


def bench_run(sim: Simulation, seconds: float) -> tuple[float, float, np.ndarray]:
    """(wall-clock and CPU real-time factors, per-step times) of the full simulator hovering
    on a DSM stream. The CPU factor (simulated seconds / this process's CPU seconds) is what
    the machine would give if no other process competed for the core."""
    stream = _Stream(sim)
    steps = round(seconds / sim.dt_s)
    times = np.empty(steps)
    try:
        start, cpu = time.perf_counter(), time.process_time()
        for k in range(steps):
            stream.pump()
            t0 = time.perf_counter()
            sim.step()
            times[k] = time.perf_counter() - t0
        wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    finally:
        stream.close()
    return seconds / wall, seconds / cpu, times


def run(args: argparse.Namespace) -> int:
    from uav_corridor.tools.errors import UsageError

    if args.seconds <= 0:
        raise UsageError("--seconds must be positive")
    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sink.bind(("127.0.0.1", 0))  # the Vicon stream goes here and is left unread
    try:
        print(f"sim benchmark: {args.platform}, physics 1 kHz, {args.seconds:g} s simulated "
              "per run")
        with Simulation(_config(args.platform, sink.getsockname()[1], False)) as sim:
            bare, physics = bench_physics(sim, 5000)
            sim.reset()
            rtf, cpu_rtf, steps = bench_run(sim, args.seconds)
            hovering = sim.fc.armed and abs(sim.physics.state()[0][2] - _Stream.HEIGHT_M) < 0.2
        print(f"{'pybullet stepSimulation (baseline)':<40} {_us(bare)}")
        print(f"{'physics step (wrench, drag, step)':<40} {_us(physics)}   x"
              f"{np.median(physics) / np.median(bare):.2f} baseline")
        print(f"{'simulator step, no camera':<40} {_us(steps)}   x"
              f"{np.median(steps) / np.median(bare):.2f} baseline")
        _verdict("real-time factor, no camera", rtf, TARGET_RTF["no camera"],
                 "" if hovering else "  (vehicle did not hover!)")
        _verdict("  same, CPU time of this process", cpu_rtf, TARGET_RTF["no camera"], "")
        _verdict("  same, from the mean step time", sim.dt_s / float(np.mean(steps)),
                 TARGET_RTF["no camera"], "")
        if not args.no_camera:
            with Simulation(_config(args.platform, sink.getsockname()[1], True)) as sim:
                rtf, _, steps = bench_run(sim, args.seconds)
                render = np.asarray(sim.camera.render_times_s)
                frames = sim.camera.counters["rendered"]
            print(f"{'render time per frame (worker)':<40} median "
                  f"{np.median(render) * 1e3:8.1f} ms   p99 "
                  f"{np.percentile(render, 99) * 1e3:8.1f} ms  ({frames} frames, 320x240)")
            _verdict("real-time factor, camera 30 Hz", rtf, TARGET_RTF["camera"], "")
    finally:
        sink.close()
    return 0


def _verdict(name: str, rtf: float, target: float, note: str) -> None:
    verdict = "ok" if rtf >= target else "UNDER"
    print(f"{name:<40} {rtf:8.2f}x        target >= {target:g}  {verdict}{note}")
