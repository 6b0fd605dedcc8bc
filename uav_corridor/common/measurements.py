"""Measurements and state estimates shared by mocap, vision, estimation and the nodes.

World frame: REP-103 ENU, z up; body frame: FLU (base_link). Stamps are seconds on the
graph's clock (sim time in the simulator, the system clock on hardware).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PoseMeasurement:
    """A pose of a tracked body in the world frame at `stamp_s` (a mocap sample)."""

    stamp_s: float
    position_m: np.ndarray  # (3,) world frame
    orientation_xyzw: np.ndarray  # (4,) unit quaternion, body -> world


@dataclass(frozen=True)
class CorridorOffsetMeasurement:
    """Normalised corridor offsets from vision at the image's capture time `stamp_s`.

    y_r = y / (width/2), z_r = z / (height/2) in the corridor frame (uav_corridor.common.corridor).
    """

    stamp_s: float
    y_r: float
    z_r: float


@dataclass(frozen=True)
class CorridorOdometryMeasurement:
    """base_link's pose in the corridor frame from the camera alone (visual_odometry_node).

    `travelled_m`: the along-corridor displacement since the odometry started (visual
    odometry: it drifts; `travelled_var_m2` is its variance, which jumps by a large amount
    when the odometry lost its tracks and restarted); `y_m`, `z_m`: the lateral and vertical
    position (from the vision's offsets), 1-sigma `position_std_m`; `orientation_xyzw`:
    base_link in the corridor frame (from the vanishing-point rotation and the camera's
    mount), 1-sigma `attitude_std_rad` per axis.
    """

    stamp_s: float
    travelled_m: float
    travelled_var_m2: float
    y_m: float
    z_m: float
    position_std_m: tuple[float, float]
    orientation_xyzw: np.ndarray  # (4,) base_link -> corridor
    attitude_std_rad: float


@dataclass(frozen=True)
class StateEstimate:
    """Position, velocity (and acceleration) estimate of the body, all in the world frame."""

    stamp_s: float
    position_m: np.ndarray  # (3,)
    velocity_m_s: np.ndarray  # (3,)
    orientation_xyzw: np.ndarray  # (4,) body -> world
    position_cov: np.ndarray  # (3, 3) m^2
    velocity_cov: np.ndarray  # (3, 3) (m/s)^2
    acceleration_m_s2: np.ndarray | None = None
    orientation_cov: np.ndarray | None = None  # (3, 3) rad^2 about x, y, z (None: unknown)
