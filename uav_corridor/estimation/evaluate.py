"""Run an estimator over recorded or synthetic streams and score it against the truth.

Used by the accuracy tests, the benchmark and the figures in docs/estimation.md.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from uav_corridor.common.command import AttitudeThrustCommand
from uav_corridor.common.measurements import PoseMeasurement
from uav_corridor.estimation.estimator import EstimatorConfig, VelocityEstimator
from uav_corridor.estimation.types import Event


@dataclass(frozen=True)
class Run:
    """Estimates at the stamps of the incorporated poses (N,), (N, 3)."""

    t_s: np.ndarray
    position_m: np.ndarray
    velocity_m_s: np.ndarray
    events: tuple[Event, ...]


def run_estimator(config: EstimatorConfig, poses: Sequence[PoseMeasurement],
                  commands: Sequence[AttitudeThrustCommand] = ()) -> Run:
    """Feed poses and commands in time order (a command's stamp is when it takes effect)."""
    estimator = VelocityEstimator(config)
    times, positions, velocities, events = [], [], [], []
    ci = 0
    for pose in poses:
        while ci < len(commands) and commands[ci].stamp_s <= pose.stamp_s:
            estimator.add_command(commands[ci], commands[ci].stamp_s)
            ci += 1
        step = estimator.add_pose(pose)
        events.append(step.event)
        if step.estimate is not None:
            times.append(step.estimate.stamp_s)
            positions.append(step.estimate.position_m)
            velocities.append(step.estimate.velocity_m_s)
    return Run(np.array(times), np.array(positions).reshape(-1, 3),
               np.array(velocities).reshape(-1, 3), tuple(events))


def rms_3d(error: np.ndarray) -> float:
    """sqrt(mean |e|^2) over rows of an (N, 3) error."""
    e = np.asarray(error, float)
    return float(np.sqrt(np.mean(np.sum(e ** 2, axis=1))))


def velocity_rms(t_s: np.ndarray, velocity_m_s: np.ndarray, truth_t_s: np.ndarray,
                 truth_velocity_m_s: np.ndarray, skip_s: float = 1.0) -> float:
    """3D RMS error against the truth interpolated to t_s, skipping the first skip_s."""
    t = np.asarray(t_s, float)
    keep = t >= t[0] + skip_s
    truth = np.column_stack([np.interp(t[keep], truth_t_s, truth_velocity_m_s[:, k])
                             for k in range(3)])
    return rms_3d(np.asarray(velocity_m_s)[keep] - truth)
