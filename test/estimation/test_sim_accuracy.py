"""Both estimators against the simulator's ground truth: the sim's vehicle flown open loop by
DSM2 frames over its real UDP receiver, its Vicon stream read back through MocapStream
exactly as mocap_bridge reads it, the estimates compared with the true velocity."""

from __future__ import annotations

import dataclasses
import socket
from functools import cache

import numpy as np
import pytest

from uav_corridor.control.radio import DsmEncoder
from uav_corridor.estimation import trajectories as tr
from uav_corridor.estimation.estimator import EstimatorConfig, VelocityEstimator
from uav_corridor.estimation.evaluate import velocity_rms
from uav_corridor.estimation.finite_difference import finite_difference_velocity
from uav_corridor.estimation.known_input import KnownInputConfig
from uav_corridor.mocap.stream import MocapStream, MocapStreamConfig
from uav_corridor.protocols.dsm import FIRMWARE_MAPPINGS, DsmFormat
from uav_corridor.protocols.rc import StickMapping
from uav_corridor.sim.config import SimConfig
from uav_corridor.sim.simulation import Simulation

pytestmark = pytest.mark.slow

DURATION_S = 7.0
RADIO_PERIOD_S = 0.011
EVALUATE_FROM_S = 2.0  # after the climb has started: the vehicle moves on every axis


@dataclasses.dataclass(frozen=True)
class Flight:
    truth_t_s: np.ndarray
    truth_velocity_m_s: np.ndarray
    pose_t_s: np.ndarray
    pose_position_m: np.ndarray
    velocities: dict[str, np.ndarray]  # estimator name -> (N, 3) at pose_t_s


@cache
def flight() -> Flight:
    vicon_rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    vicon_rx.bind(("127.0.0.1", 0))
    vicon_rx.setblocking(False)
    base = SimConfig()
    config = dataclasses.replace(
        base, real_time_factor=0.0, seed=3,
        camera=dataclasses.replace(base.camera, enabled=False),
        vicon=dataclasses.replace(base.vicon, port=vicon_rx.getsockname()[1]),
        radio=dataclasses.replace(base.radio, dsm2_port=0, mavlink_port=0))
    radio_tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    encoder = DsmEncoder(DsmFormat.DSM2_2048_11MS, FIRMWARE_MAPPINGS["px4"])
    sticks = StickMapping()
    stream = MocapStream(MocapStreamConfig(latency_s=config.vicon.latency_s))
    with Simulation(config, camera=False) as sim:
        a_max = sim.platform.max_thrust_accel_m_s2
        estimators = {
            "kalman": VelocityEstimator(EstimatorConfig(
                command=KnownInputConfig(enabled=False))),
            "kalman+command": VelocityEstimator(EstimatorConfig(
                command=KnownInputConfig(max_thrust_accel_m_s2=a_max))),
            "observer": VelocityEstimator(EstimatorConfig(
                method="observer", command=KnownInputConfig(enabled=False))),
            "observer+command": VelocityEstimator(EstimatorConfig(
                method="observer", command=KnownInputConfig(max_thrust_accel_m_s2=a_max))),
        }
        truth, poses = [], []
        velocities: dict[str, list[np.ndarray]] = {name: [] for name in estimators}
        next_radio = 0.0
        while sim.time_s < DURATION_S:
            t = sim.time_s
            if t >= next_radio - 1e-9:
                cmd = tr.open_loop_flight(t, sim.platform.hover_thrust_fraction)
                radio_tx.sendto(encoder.next_frame(sticks.command_to_us(cmd)),
                                ("127.0.0.1", sim.dsm_endpoint.port))
                for est in estimators.values():
                    est.add_command(cmd, t)
                next_radio += RADIO_PERIOD_S
            out = sim.step()
            if out is not None and out.ground_truth is not None:
                truth.append((out.ground_truth.stamp_s, *out.ground_truth.velocity_m_s))
            while True:
                try:
                    data, (sender, _) = vicon_rx.recvfrom(65535)
                except BlockingIOError:
                    break
                for tracked in stream.ingest(data, sender, sim.time_s):
                    m = tracked.measurement
                    poses.append((m.stamp_s, *m.position_m))
                    for name, est in estimators.items():
                        step = est.add_pose(m)
                        assert step.estimate is not None, step.event
                        velocities[name].append(step.estimate.velocity_m_s)
    vicon_rx.close()
    radio_tx.close()
    truth_a, poses_a = np.array(truth), np.array(poses)
    return Flight(truth_a[:, 0], truth_a[:, 1:4], poses_a[:, 0], poses_a[:, 1:4],
                  {name: np.array(v) for name, v in velocities.items()})


def rms(f: Flight, t: np.ndarray, v: np.ndarray) -> float:
    keep = t >= EVALUATE_FROM_S
    return velocity_rms(t[keep], v[keep], f.truth_t_s, f.truth_velocity_m_s, skip_s=0.0)


def test_the_flight_moves_on_every_axis() -> None:
    f = flight()
    moving = f.truth_velocity_m_s[f.truth_t_s >= EVALUATE_FROM_S]
    assert np.all(np.abs(moving).max(axis=0) > 0.5)
    assert f.pose_t_s.size >= 0.98 * DURATION_S * 100  # the 100 Hz stream arrived


@pytest.mark.parametrize(("name", "bound"), [
    ("kalman", 0.03), ("kalman+command", 0.03), ("observer", 0.04), ("observer+command", 0.03)])
def test_estimators_against_the_sim_ground_truth(name: str, bound: float) -> None:
    f = flight()
    error = rms(f, f.pose_t_s, f.velocities[name])
    assert error <= bound
    t_fd, v_fd = finite_difference_velocity(f.pose_t_s, f.pose_position_m)
    assert rms(f, t_fd, v_fd) > 2 * error


def test_the_command_input_helps_on_the_simulated_vehicle() -> None:
    f = flight()
    for method in ("kalman", "observer"):
        assert (rms(f, f.pose_t_s, f.velocities[f"{method}+command"])
                < rms(f, f.pose_t_s, f.velocities[method]))
