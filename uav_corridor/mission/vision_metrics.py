"""The vision-only segment of a flight: where the mocap was gone and the camera alone held
the estimate (issue 15), and how well it did.

The segment runs from the last mocap pose before the longest gap (of more than `GAP_S`)
while flying (the vehicle left the capture volume) to the first pose after it
(re-acquisition).
Errors are the estimate (/state/odometry) against the simulator's truth, in the corridor
frame (x along, y lateral, z vertical) and yaw, each sampled at the estimate's stamps:

- lateral, vertical and yaw RMS over the segment;
- along-corridor drift at re-acquisition: the estimate's x error just before the first
  returning pose (what the mocap finds), as a fraction of the distance flown without mocap
  (the path length along the corridor in the segment);
- the path against the plan: the true lateral and vertical position against the plan's at
  the same x; the plan is the controller's setpoint (the plan's reference) as a function of
  x, over the corridor phases;
- the transients: at the hand-over and the re-acquisition, the largest step of the
  estimate in one sample (beyond what its velocity explains) and the largest deviation of the
  true velocity from the setpoint's in the `TRANSIENT_S` after the event (minus the same
  figure in the `TRANSIENT_S` before it: what the event added).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uav_corridor.mission.flightlog import FlightLog, Series

#: a mocap silence longer than this while flying may be the vision-only segment
GAP_S = 0.5
#: ... when it lasts at least this long: a hand-over to the camera is a stretch of flight;
#: shorter silences in the record are dropouts, or gaps of the bag itself (R9: up to 0.9 s
#: on a loaded machine, which made a mocap-everywhere flight judged as a vision-only one)
MIN_SEGMENT_S = 2.0
#: window after (and before) an event in which its transient is measured
TRANSIENT_S = 2.0
#: phases whose setpoints are the corridor plan
PLAN_PHASES = ("corridor", "corridor_back")
FLYING = ("hover_start", "corridor", "hover_end", "corridor_back", "hover_back")


@dataclass(frozen=True)
class VisionOnlyMetrics:
    start_s: float  # hand-over: the last pose before the gap
    end_s: float  # re-acquisition: the first pose after it (nan: never re-acquired)
    samples: int
    lateral_rms_m: float
    vertical_rms_m: float
    along_rms_m: float
    yaw_rms_deg: float
    distance_m: float  # flown along the corridor without mocap
    drift_m: float  # the estimate's x error found at re-acquisition (signed)
    path_lateral_rms_m: float  # the true path against the plan, lateral
    path_vertical_rms_m: float
    closest_wall_m: float  # in the segment
    handover_step_m: float
    handover_velocity_m_s: float
    reacquire_step_m: float
    reacquire_velocity_m_s: float

    @property
    def drift_fraction(self) -> float:
        return abs(self.drift_m) / self.distance_m if self.distance_m > 0 else math.nan


def _rms(v: np.ndarray) -> float:
    v = v[np.isfinite(v)]
    return float(np.sqrt(np.mean(v * v))) if len(v) else math.nan


def _wrap_deg(a: np.ndarray) -> np.ndarray:
    return np.degrees(np.arctan2(np.sin(a), np.cos(a)))


def segment(log: FlightLog) -> tuple[float, float] | None:
    """(hand-over, re-acquisition) times of the longest mocap gap while flying (nan when
    the mocap never came back), or None."""
    t = log.mocap_position.t_s
    if len(t) < 2 or not log.phases:
        return None
    flying = [(s.start_s, s.end_s) for s in log.phases if s.name in FLYING]
    candidates = [(float(t[i + 1] - t[i]), float(t[i]), float(t[i + 1]))
                  for i in np.flatnonzero(np.diff(t) >= MIN_SEGMENT_S)
                  if any(a <= t[i] < b for a, b in flying)]
    if flying and t[-1] < flying[-1][1] - GAP_S and any(a <= t[-1] < b for a, b in flying):
        candidates.append((flying[-1][1] - float(t[-1]), float(t[-1]), math.nan))
    if not candidates:
        return None
    _, t0, t1 = max(candidates)
    return t0, t1


def plan_profile(log: FlightLog) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """The plan's (x, y, z) in the corridor frame from the setpoints of the corridor phases,
    sorted by x (the way in and back share one profile)."""
    sp = log.setpoint_position
    mask = np.zeros(len(sp), bool)
    for span in log.phases:
        if span.name in PLAN_PHASES:
            mask |= (sp.t_s >= span.start_s) & (sp.t_s < span.end_s)
    if mask.sum() < 2:
        return None
    p = log.corridor.to_corridor(sp.values[mask])
    order = np.argsort(p[:, 0], kind="stable")
    return p[order, 0], p[order, 1], p[order, 2]


def _step(est: Series, t0: float) -> float:
    """Largest position step of the estimate within TRANSIENT_S of t0 beyond v dt."""
    w = est.between(t0 - 0.2, t0 + TRANSIENT_S)
    if len(w) < 3:
        return math.nan
    dp = np.diff(w.values[:, :3], axis=0)
    dt = np.diff(w.t_s)[:, None]
    return float(np.max(np.linalg.norm(dp - w.values[:-1, 3:6] * dt, axis=1)))


def _velocity_deviation(log: FlightLog, t0: float) -> float:
    """Largest |true velocity - setpoint velocity| in TRANSIENT_S after t0, less the same
    before it."""
    sp = log.setpoint_position
    if len(sp) < 3:
        return math.nan

    def worst(a: float, b: float) -> float:
        w = sp.between(a, b)
        if len(w) < 3:  # (an empty window: the mask below would be one too long)
            return math.nan
        keep = np.r_[True, np.diff(w.t_s) > 1e-6]  # one setpoint per stamp
        w = Series(w.t_s[keep], w.values[keep])
        if len(w) < 3:
            return math.nan
        v_sp = np.gradient(w.values, w.t_s, axis=0)
        v = log.truth_velocity.at(w.t_s)
        return float(np.nanmax(np.linalg.norm(v - v_sp, axis=1)))

    after, before = worst(t0, t0 + TRANSIENT_S), worst(t0 - TRANSIENT_S, t0)
    return max(after - (before if math.isfinite(before) else 0.0), 0.0)


def vision_only_metrics(log: FlightLog, truth_yaw: Series | None = None
                        ) -> VisionOnlyMetrics | None:
    seg = segment(log)
    if seg is None or len(log.estimate_position) < 2:
        return None
    t0, t1 = seg
    c = log.corridor
    end = t1 if math.isfinite(t1) else log.end_s
    est = log.estimate_position.between(t0, end)
    t = est.t_s
    truth = log.truth_position.at(t)
    ok = np.all(np.isfinite(truth), axis=1)
    err = c.to_corridor(est.values[ok]) - c.to_corridor(truth[ok])
    yaw_rms = math.nan
    if truth_yaw is not None and len(log.estimate_yaw):
        e_yaw = log.estimate_yaw.between(t0, end)
        yaw_rms = _rms(_wrap_deg(e_yaw.values[:, 0] - truth_yaw.at(e_yaw.t_s)[:, 0]))
    along = c.to_corridor(log.truth_position.between(t0, end).values)[:, 0]
    distance = float(np.sum(np.abs(np.diff(along)))) if len(along) > 1 else 0.0
    drift = math.nan
    if math.isfinite(t1):
        before = log.estimate_position.between(t1 - 0.3, t1)
        if len(before):
            x_est = c.to_corridor(before.values[-1])[0]
            x_true = c.to_corridor(log.truth_position.at(np.array([before.t_s[-1]]))[0])[0]
            drift = float(x_est - x_true)
    path_y = path_z = math.nan
    profile = plan_profile(log)
    flown = log.truth_position.between(t0, end)
    if profile is not None and len(flown):
        p = c.to_corridor(flown.values)
        plan_y = np.interp(p[:, 0], profile[0], profile[1], left=np.nan, right=np.nan)
        plan_z = np.interp(p[:, 0], profile[0], profile[2], left=np.nan, right=np.nan)
        path_y, path_z = _rms(p[:, 1] - plan_y), _rms(p[:, 2] - plan_z)
    closest = math.nan
    if len(flown):
        p = c.to_corridor(flown.values)
        inside = (p[:, 0] >= 0) & (p[:, 0] <= c.length_m)
        if inside.any():
            closest = float(np.min(np.minimum(c.half_width_m - np.abs(p[inside, 1]),
                                              c.half_height_m - np.abs(p[inside, 2]))))
    both = Series(log.estimate_position.t_s, np.column_stack([
        log.estimate_position.values, log.estimate_velocity.at(log.estimate_position.t_s)]))
    return VisionOnlyMetrics(
        t0, t1, int(ok.sum()), _rms(err[:, 1]), _rms(err[:, 2]), _rms(err[:, 0]), yaw_rms,
        distance, drift, path_y, path_z, closest, _step(both, t0),
        _velocity_deviation(log, t0),
        _step(both, t1) if math.isfinite(t1) else math.nan,
        _velocity_deviation(log, t1) if math.isfinite(t1) else math.nan)


def error_series(log: FlightLog, truth_yaw: Series | None, t0: float, t1: float
                 ) -> dict[str, Series]:
    """The estimate's errors over [t0, t1): along, lateral, vertical (m), yaw (deg)."""
    c = log.corridor
    est = log.estimate_position.between(t0, t1)
    truth = log.truth_position.at(est.t_s)
    ok = np.all(np.isfinite(truth), axis=1)
    err = c.to_corridor(est.values[ok]) - c.to_corridor(truth[ok])
    out = {name: Series(est.t_s[ok], err[:, k]) for k, name in
           enumerate(("along", "lateral", "vertical"))}
    if truth_yaw is not None and len(log.estimate_yaw):
        e = log.estimate_yaw.between(t0, t1)
        out["yaw"] = Series(e.t_s, _wrap_deg(e.values[:, 0] - truth_yaw.at(e.t_s)[:, 0]))
    return out
