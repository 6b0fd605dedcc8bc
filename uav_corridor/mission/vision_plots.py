"""The report's plots of the vision-only segment (issue 15): the estimate's error against
the truth over time, the path against the plan, and the hand-over and re-acquisition."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from uav_corridor.mission.flightlog import FlightLog, Series
from uav_corridor.mission.vision_metrics import VisionOnlyMetrics, error_series, plan_profile

PLOTS = {
    "vision_only_error.png": "The estimate's error against the simulator's truth while the "
                             "camera alone held it (no mocap): along the corridor, lateral "
                             "and vertical (cm), yaw (deg), over time.",
    "path_plan.png": "The true path in the corridor frame (from above and from the side) "
                     "against the plan (the controller's reference), the corridor's walls, "
                     "floor and ceiling; the vision-only part in red.",
    "handover.png": "The hand-over to vision (left) and the re-acquisition of the mocap "
                    "(right): the estimate (blue) and the truth (red) along the corridor and "
                    "laterally, and the true speed against the setpoint's.",
}


def plot_vision_only(log: FlightLog, v: VisionOnlyMetrics, truth_yaw: Series | None,
                     out_dir: Path, save: Any) -> list[Path]:
    import matplotlib.pyplot as plt

    paths = []
    t0 = log.start_s
    end = v.end_s if math.isfinite(v.end_s) else log.end_s
    errors = error_series(log, truth_yaw, v.start_s, end)
    fig, axes = plt.subplots(4, 1, figsize=(10, 8), sharex=True)
    for ax, (name, unit, scale) in zip(axes, (("along", "cm", 100), ("lateral", "cm", 100),
                                               ("vertical", "cm", 100), ("yaw", "deg", 1)),
                                       strict=True):
        series = errors.get(name)
        if series is not None and len(series):
            ax.plot(series.t_s - t0, series.values[:, 0] * scale, "b-", lw=0.8)
        ax.axhline(0.0, color="k", lw=0.5)
        ax.set_ylabel(f"{name} [{unit}]")
    axes[0].set_title("estimate - truth, vision only")
    axes[-1].set_xlabel("time [s]")
    fig.tight_layout()
    paths.append(save(fig, out_dir / "vision_only_error.png"))

    c = log.corridor
    fig, (top, side) = plt.subplots(2, 1, figsize=(10, 7), sharex=True)
    truth = c.to_corridor(log.truth_position.values) if len(log.truth_position) else None
    for ax, k, half, label in ((top, 1, c.half_width_m, "y"), (side, 2, c.half_height_m, "z")):
        for sign in (1, -1):
            ax.plot([0, c.length_m], [sign * half] * 2, "k-", lw=2)
        profile = plan_profile(log)
        if profile is not None:
            ax.plot(profile[0], profile[k], "g--", lw=1.2, label="plan")
        if truth is not None:
            inside = truth[:, 0] > -1.0
            ax.plot(truth[inside, 0], truth[inside, k], "-", color="0.6", lw=0.8,
                    label="truth (mocap)")
            seg = (log.truth_position.t_s >= v.start_s) & (log.truth_position.t_s < end)
            ax.plot(truth[seg, 0], truth[seg, k], "r-", lw=1, label="truth (vision only)")
        ax.set_ylabel(f"{label} corridor [m]")
    top.set_title("from above")
    side.set_title("from the side")
    side.set_xlabel("x along the corridor [m]")
    top.legend(loc="upper right")
    fig.tight_layout()
    paths.append(save(fig, out_dir / "path_plan.png"))

    events = [(v.start_s, "hand-over")] + ([(v.end_s, "re-acquisition")]
                                           if math.isfinite(v.end_s) else [])
    fig, axes = plt.subplots(3, len(events), figsize=(10, 7), squeeze=False)
    for col, (te, name) in enumerate(events):
        est = log.estimate_position.between(te - 3.0, te + 3.0)
        tru = log.truth_position.between(te - 3.0, te + 3.0)
        for row, k in enumerate((0, 1)):
            ax = axes[row][col]
            if len(tru):
                ax.plot(tru.t_s - te, c.to_corridor(tru.values)[:, k], "r-", lw=1,
                        label="truth")
            if len(est):
                ax.plot(est.t_s - te, c.to_corridor(est.values)[:, k], "b-", lw=0.8,
                        label="estimate")
            ax.axvline(0.0, color="k", lw=0.5)
            ax.set_ylabel(("x", "y")[row] + " corridor [m]")
        ax = axes[2][col]
        if len(tru):
            speed = np.linalg.norm(log.truth_velocity.at(tru.t_s), axis=1)
            ax.plot(tru.t_s - te, speed, "r-", lw=1, label="true speed")
        sp = log.setpoint_position.between(te - 3.0, te + 3.0)
        keep = np.r_[True, np.diff(sp.t_s) > 1e-6] if len(sp) else np.zeros(0, bool)
        if keep.sum() > 2:
            v_sp = np.gradient(sp.values[keep], sp.t_s[keep], axis=0)
            ax.plot(sp.t_s[keep] - te, np.linalg.norm(v_sp, axis=1), "g--", lw=1,
                    label="setpoint speed")
        ax.axvline(0.0, color="k", lw=0.5)
        ax.set_ylabel("speed [m/s]")
        ax.set_xlabel(f"time from the {name} [s]")
        axes[0][col].set_title(name)
    axes[0][0].legend(loc="best")
    axes[2][0].legend(loc="best")
    fig.tight_layout()
    paths.append(save(fig, out_dir / "handover.png"))
    return paths
