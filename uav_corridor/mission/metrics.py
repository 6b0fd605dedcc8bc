"""The flight report's figures, computed from a FlightLog.

- hover position RMS: 3D distance to the setpoint during each hover phase, after the first
  `settle_s` of the phase (the transient after a takeoff or a stop is not hover quality);
- corridor centre-line RMS: the lateral offset y of the true position in the corridor frame
  during the corridor phase, as a fraction of the half-width;
- vision offset error: |estimated - true| y_r and z_r of the camera, the truth taken at each
  estimate's stamp;
- velocity estimate RMS: 3D error of the estimated velocity against the truth;
- closest approach: the smallest distance from the vehicle's centre to a wall, the floor or the
  ceiling while inside the corridor and flying (takeoff and landing excluded);
- contacts: every contact the simulator reported, split into touchdowns (on the floor plane,
  outside the flight phases: before the takeoff, at the landing) and collisions (walls,
  ceiling, doors, and the floor hit in flight).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from uav_corridor.mission.flightlog import FlightLog, Series
from uav_corridor.mission.vision_metrics import VisionOnlyMetrics, vision_only_metrics

HOVER_PHASES = ("hover", "hover_start", "hover_end")
#: phases on or near the ground: not counted in the closest approach to the floor
GROUND_PHASES = ("preflight", "arming", "takeoff", "landing", "done", "failed")
#: phases in the air: a floor contact in one of them is a crash, not a touchdown
FLIGHT_PHASES = ("hover_start", "corridor", "hover_end", "hover", "waypoints")
#: a contact point this close to the floor plane is a touchdown, not a collision
FLOOR_TOLERANCE_M = 0.02
CORRIDOR_PHASES = ("corridor",)


@dataclass(frozen=True)
class FlightMetrics:
    hover_rms_m: dict[str, float]  # per hover phase span ("hover_start#1")
    tracking_rms_m: dict[str, float]  # per phase span, 3D position vs setpoint
    corridor_lateral_rms_frac: float  # RMS of y / half-width during the corridor phase
    corridor_vertical_rms_frac: float
    vision_y_error_median: float
    vision_z_error_median: float
    vision_samples: int
    velocity_rms_m_s: float
    closest_wall_m: float
    contacts: int  # walls, ceiling, doors: anything but touching the floor
    floor_contacts: int  # touchdowns (landing, or resting before the takeoff)
    duration_s: float
    vision_only: VisionOnlyMetrics | None = None  # the segment without mocap, if any

    @property
    def hover_rms_worst_m(self) -> float:
        values = [v for v in self.hover_rms_m.values() if math.isfinite(v)]
        return max(values) if values else math.nan


def _rms(values: np.ndarray) -> float:
    values = values[np.all(np.isfinite(values), axis=1)] if values.ndim == 2 else values
    if len(values) == 0:
        return math.nan
    if values.ndim == 2:
        return float(np.sqrt(np.mean(np.sum(values ** 2, axis=1))))
    return float(np.sqrt(np.mean(values ** 2)))


def _in_phases(log: FlightLog, t_s: np.ndarray, exclude: tuple[str, ...]) -> np.ndarray:
    """Samples inside a phase span whose name is not excluded (all, if there are no phases)."""
    if not log.phases:
        return np.ones(len(t_s), bool)
    mask = np.zeros(len(t_s), bool)
    for span in log.phases:
        if span.name not in exclude:
            mask |= (t_s >= span.start_s) & (t_s < span.end_s)
    return mask


def _span_label(name: str, index: int) -> str:
    return f"{name}#{index + 1}"


def tracking_errors(log: FlightLog, settle_s: float) -> tuple[dict[str, float],
                                                                dict[str, float]]:
    hover, tracking = {}, {}
    counts: dict[str, int] = {}
    for span in log.phases:
        index = counts.get(span.name, 0)
        counts[span.name] = index + 1
        label = _span_label(span.name, index)
        truth = log.truth_position.between(span.start_s, span.end_s)
        if len(truth) == 0 or len(log.setpoint_position) < 2:
            continue
        error = truth.values - log.setpoint_position.at(truth.t_s)
        tracking[label] = _rms(error)
        if span.name in HOVER_PHASES:
            settled = truth.t_s >= span.start_s + settle_s
            hover[label] = _rms(error[settled]) if settled.any() else math.nan
    return hover, tracking


def camera_positions(log: FlightLog, t_s: np.ndarray, orientations: Series | None
                     ) -> np.ndarray:
    """True camera positions: base_link position plus the rotated mounting offset."""
    base = log.truth_position.at(t_s)
    offset = np.asarray(log.camera_offset_m, float)
    if orientations is None or not np.any(offset):
        return base
    quats = orientations.at(t_s)
    good = np.all(np.isfinite(quats), axis=1)
    out = base.copy()
    if good.any():
        out[good] += Rotation.from_quat(quats[good]).apply(offset)
    return out


def truth_yaw(orientations: Series | None) -> Series | None:
    """Yaw (rad) of the true orientations (xyzw)."""
    if orientations is None or len(orientations) == 0:
        return None
    x, y, z, w = orientations.values.T
    return Series(orientations.t_s, np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))


def compute_metrics(log: FlightLog, settle_s: float = 2.0,
                    truth_orientation: Series | None = None) -> FlightMetrics:
    corridor = log.corridor
    hover, tracking = tracking_errors(log, settle_s)

    lateral, vertical = [], []
    for span in log.phases:
        if span.name in CORRIDOR_PHASES:
            truth = log.truth_position.between(span.start_s, span.end_s)
            p = corridor.to_corridor(truth.values)
            inside = (p[:, 0] >= 0) & (p[:, 0] <= corridor.length_m)
            lateral.append(p[inside, 1] / corridor.half_width_m)
            vertical.append(p[inside, 2] / corridor.half_height_m)
    lat = np.concatenate(lateral) if lateral else np.zeros(0)
    ver = np.concatenate(vertical) if vertical else np.zeros(0)

    y_err = z_err = np.zeros(0)
    if len(log.vision_offsets):
        cams = camera_positions(log, log.vision_offsets.t_s, truth_orientation)
        ok = np.all(np.isfinite(cams), axis=1)
        p = corridor.to_corridor(cams[ok])
        inside = (p[:, 0] >= 0) & (p[:, 0] <= corridor.length_m)
        true_y = p[inside, 1] / corridor.half_width_m
        true_z = p[inside, 2] / corridor.half_height_m
        est = log.vision_offsets.values[ok][inside]
        y_err, z_err = np.abs(est[:, 0] - true_y), np.abs(est[:, 1] - true_z)

    vel_err = np.zeros((0, 3))
    if len(log.estimate_velocity):
        vel_err = log.estimate_velocity.values - log.truth_velocity.at(
            log.estimate_velocity.t_s)

    closest = math.inf
    flying = _in_phases(log, log.truth_position.t_s, exclude=GROUND_PHASES)
    if flying.any():
        p = corridor.to_corridor(log.truth_position.values[flying])
        inside = (p[:, 0] >= 0) & (p[:, 0] <= corridor.length_m)
        if inside.any():
            gaps = np.minimum(corridor.half_width_m - np.abs(p[inside, 1]),
                              corridor.half_height_m - np.abs(p[inside, 2]))
            closest = float(gaps.min())

    floor_z = corridor.origin_m[2] - corridor.half_height_m
    times = np.array([t for t, _p in log.contacts])
    on_ground = _in_phases(log, times, exclude=FLIGHT_PHASES) if len(times) else times
    on_floor = sum(1 for (_t, p), ground in zip(log.contacts, on_ground, strict=True)
                   if ground and p[2] <= floor_z + FLOOR_TOLERANCE_M)
    return FlightMetrics(
        hover_rms_m=hover, tracking_rms_m=tracking,
        corridor_lateral_rms_frac=_rms(lat), corridor_vertical_rms_frac=_rms(ver),
        vision_y_error_median=float(np.median(y_err)) if len(y_err) else math.nan,
        vision_z_error_median=float(np.median(z_err)) if len(z_err) else math.nan,
        vision_samples=len(y_err), velocity_rms_m_s=_rms(vel_err), closest_wall_m=closest,
        contacts=len(log.contacts) - on_floor, floor_contacts=on_floor,
        duration_s=log.end_s - log.start_s,
        vision_only=vision_only_metrics(log, truth_yaw(truth_orientation)))


@dataclass(frozen=True)
class Criterion:
    name: str
    value: float
    limit: float
    unit: str = ""

    @property
    def passed(self) -> bool:
        return math.isfinite(self.value) and self.value <= self.limit


def verdict_criteria(m: FlightMetrics) -> list[Criterion]:
    """The mission's pass/fail criteria: with a vision-only segment issue 15's targets (and
    the hover with mocap before it), else issue 9's acceptance figures."""
    v = m.vision_only
    if v is not None:
        first_hover = next((r for k, r in m.hover_rms_m.items()
                            if k.startswith("hover_start")), math.nan)
        return [
            Criterion("wall contacts", float(m.contacts), 0.0),
            Criterion("hover position RMS (before the corridor, mocap)", first_hover, 0.03,
                      "m"),
            Criterion("vision-only estimate error lateral RMS", v.lateral_rms_m, 0.03, "m"),
            Criterion("vision-only estimate error vertical RMS", v.vertical_rms_m, 0.03, "m"),
            Criterion("vision-only estimate error yaw RMS", v.yaw_rms_deg, 1.0, "deg"),
            Criterion("along-corridor drift at re-acquisition / distance without mocap",
                      v.drift_fraction, 0.02),
            Criterion("path against the plan lateral RMS", v.path_lateral_rms_m, 0.05, "m"),
            Criterion("path against the plan vertical RMS", v.path_vertical_rms_m, 0.05, "m"),
        ]
    return [
        Criterion("wall contacts", float(m.contacts), 0.0),
        Criterion("hover position RMS (worst hover)", m.hover_rms_worst_m, 0.03, "m"),
        Criterion("corridor lateral RMS / half-width", m.corridor_lateral_rms_frac, 0.08),
        Criterion("vision y_r error median", m.vision_y_error_median, 0.05),
        Criterion("vision z_r error median", m.vision_z_error_median, 0.05),
    ]
