"""Fusing the camera's corridor pose (`CorridorOdometryMeasurement`) into the Kalman filter.

What one /vision/odometry message measures (world = ENU, corridor frame from
`CorridorGeometry`: axes e_x ahead, e_y left, e_z up, origin o):

- lateral and vertical position:  y = e_y . (p - o),  z = e_z . (p - o);
- along the corridor, through the visual odometry's distance travelled: s = e_x . p + b,
  where b is the odometry's unknown offset, an extra filter state (a random walk: its
  variance grows by what the odometry's own variance grew, i.e. by each keyframe change's
  error; a jump of the odometry's variance beyond `restart_variance_m2` means it restarted:
  b is forgotten and the next measurement sets it again). So x is observed only through
  displacements: absolutely only while mocap ties b down, and its variance grows once the
  mocap is gone;
- yaw: the vision's attitude in the corridor plus the corridor's heading, fused in the
  heading filter (`estimation.heading`).

A measurement taken `lag` seconds before the filter's time (mocap drives the filter and the
image is older than the last pose) is compared with the state moved back by the lag:
p(t - lag) = p - lag v + lag^2/2 (a + u), with u the known input's acceleration; a rotation
rate r likewise moves the yaw back by lag r. Each measurement is gated on its Mahalanobis
distance (`gate_sigma`): a rejected one is counted and changes nothing; after
`max_rejections` in a row the filter's variance of that quantity is widened by the
innovation so that it converges onto the vision again, over a few frames, instead of
jumping.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from uav_corridor.common.corridor import CorridorGeometry
from uav_corridor.common.measurements import CorridorOdometryMeasurement
from uav_corridor.estimation.heading import HeadingFilter
from uav_corridor.estimation.kalman import KalmanBackend
from uav_corridor.estimation.types import Event, InvalidMeasurementError
from uav_corridor.util.config import param


@dataclass(frozen=True)
class OdometryFusionConfig:
    gate_sigma: float = param(4.0, "vision measurements further than this many sigmas from "
                              "the prediction are rejected", min=1.0, max=100.0)
    odometry_noise_m: float = param(0.006, "noise of the visual odometry's distance relative "
                                    "to its current keyframe, 1 sigma", min=1e-5, max=10.0,
                                    unit="m")
    restart_variance_m2: float = param(1.0, "a jump of the odometry's variance beyond this "
                                       "means it restarted (its offset is forgotten)",
                                       min=1e-3, max=1e9, unit="m^2")
    max_rejections: int = param(10, "rejections of one quantity in a row before its "
                                "variance is widened to converge onto the vision", min=1,
                                max=10000)
    fuse_yaw: bool = param(True, "fuse the vision's yaw in the heading filter")


def _lagged_row(e: np.ndarray, lag_s: float, order: int, dim: int) -> np.ndarray:
    """H row measuring e . p(t - lag) from the state at t (ordered by derivative)."""
    row = np.zeros(dim)
    row[0:3] = e
    row[3:6] = -lag_s * e
    if order == 3:
        row[6:9] = 0.5 * lag_s * lag_s * e
    return row


class OdometryFusion:
    """The vision-odometry measurement model on a `KalmanBackend` with one extra state (b,
    the last one) and a `HeadingFilter`. `update` returns the events of one message."""

    def __init__(self, config: OdometryFusionConfig, corridor: CorridorGeometry) -> None:
        self.config = config
        self.corridor = corridor
        r = corridor.world_from_corridor()
        self.e_x, self.e_y, self.e_z = r[:, 0], r[:, 1], r[:, 2]
        self.origin = np.asarray(corridor.origin_m, float)
        self.reset()

    def reset(self) -> None:
        self._last_var: float | None = None
        self._rejections = {"position": 0, "odometry": 0, "yaw": 0}
        self.attitude_xyzw: np.ndarray | None = None  # the last vision attitude (world)
        self.attitude_stamp_s = -math.inf
        self.attitude_var = 1.0

    def update(self, kf: KalmanBackend, heading: HeadingFilter, m: CorridorOdometryMeasurement,
               lag_s: float, input_accel: np.ndarray | None, yaw_rate_rad_s: float,
               jitter_s: float = 0.0) -> list[Event]:
        """Fuse one message; `jitter_s`: the stamps' 1-sigma uncertainty. A frame stamped
        delta late sees the vehicle where it was delta earlier: its y, z and distance are
        off together by -v delta, so the three are one measurement with the noise
        R + jitter^2 u u^T, u = the velocity in the measurement's axes (a late frame's
        error along the motion is discounted, not what is across it); the yaw likewise by
        the yaw rate."""
        values = np.array([m.travelled_m, m.travelled_var_m2, m.y_m, m.z_m,
                           *m.position_std_m, *m.orientation_xyzw, m.attitude_std_rad])
        if not np.all(np.isfinite(values)) or not math.isfinite(m.stamp_s):
            raise InvalidMeasurementError(f"non-finite vision odometry at {m.stamp_s}")
        events = self._pose(kf, m, lag_s, input_accel, jitter_s)
        world_from_body = Rotation.from_matrix(self.corridor.world_from_corridor()) * \
            Rotation.from_quat(m.orientation_xyzw)
        if m.stamp_s >= self.attitude_stamp_s:
            self.attitude_xyzw, self.attitude_stamp_s = world_from_body.as_quat(), m.stamp_s
            self.attitude_var = m.attitude_std_rad ** 2
        if self.config.fuse_yaw:
            yaw = float(world_from_body.as_euler("ZYX")[0])
            std = math.hypot(m.attitude_std_rad, jitter_s * yaw_rate_rad_s)
            events.append(self._yaw(heading, yaw, std, lag_s, yaw_rate_rad_s))
        return events

    # --- the measurements --------------------------------------------------------------------

    def _gated(self, key: str, d2: float) -> bool:
        """True to fuse (within `gate_sigma` in Mahalanobis distance); counts rejections in
        a row."""
        if d2 <= self.config.gate_sigma ** 2:
            self._rejections[key] = 0
            return True
        self._rejections[key] += 1
        return False

    def _widen(self, key: str) -> bool:
        if self._rejections[key] < self.config.max_rejections:
            return False
        self._rejections[key] = 0
        return True

    def _pose(self, kf: KalmanBackend, m: CorridorOdometryMeasurement, lag_s: float,
              u: np.ndarray | None, jitter_s: float) -> list[Event]:
        """y, z and the distance travelled as one measurement (rows y, z, s)."""
        bias = kf.dim - 1
        h = np.vstack([_lagged_row(e, lag_s, kf.order, kf.dim)
                       for e in (self.e_y, self.e_z, self.e_x)])
        h[2, bias] = 1.0
        z = np.array([m.y_m + self.e_y @ self.origin, m.z_m + self.e_z @ self.origin,
                      m.travelled_m])
        if u is not None:
            z -= 0.5 * lag_s * lag_s * np.array([self.e_y @ u, self.e_z @ u, self.e_x @ u])
        v = kf.velocity()
        motion = np.array([self.e_y @ v, self.e_z @ v, self.e_x @ v])
        r = np.diag([m.position_std_m[0] ** 2, m.position_std_m[1] ** 2,
                     self.config.odometry_noise_m ** 2]) + jitter_s ** 2 * np.outer(motion,
                                                                                   motion)
        events = []
        grown = None if self._last_var is None else m.travelled_var_m2 - self._last_var
        self._last_var = m.travelled_var_m2
        if grown is None or abs(grown) > self.config.restart_variance_m2:
            kf.set_state(bias, 0.0, KalmanBackend.UNKNOWN_VARIANCE)  # set by this one
            events.append(Event.VISION_ODOMETRY_RESTARTED)
        else:
            kf.add_variance(bias, max(grown, 0.0))
        fused: list[int] = []
        for key, rows in (("position", [0, 1]), ("odometry", [2])):
            d2 = kf.mahalanobis2(h[rows], z[rows], r[np.ix_(rows, rows)])
            if self._gated(key, d2):
                fused += rows
            elif self._widen(key):  # rejected too often: widen, then fuse
                nu = kf.innovation_h(h[rows], z[rows])
                if key == "position":
                    axes = np.column_stack([self.e_y, self.e_z])
                    kf.kf.P[:3, :3] += axes @ np.diag(np.square(nu)) @ axes.T
                else:
                    kf.add_variance(bias, float(nu[0] ** 2))
                fused += rows
                events.append(Event.VISION_WIDENED)
            else:
                events.append(Event.VISION_POSITION_REJECTED if key == "position"
                              else Event.VISION_ODOMETRY_REJECTED)
        if fused:
            kf.update_h(h[fused], z[fused], r[np.ix_(fused, fused)])
            events.insert(0, Event.VISION_FUSED)
        return events

    def _yaw(self, heading: HeadingFilter, yaw: float, std: float, lag_s: float,
             rate: float) -> Event:
        if heading.initialised and not self._gated(
                "yaw", heading.mahalanobis2(yaw, std, lag_s, rate)):
            if not self._widen("yaw"):
                return Event.VISION_YAW_REJECTED
            heading.kf.P += heading.innovation(yaw, lag_s, rate) ** 2
            heading.update(yaw, std, lag_s, rate)
            return Event.VISION_WIDENED
        heading.update(yaw, std, lag_s, rate)
        return Event.VISION_FUSED
