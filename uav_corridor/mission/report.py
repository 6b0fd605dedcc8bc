"""Write the flight report: report.md, report.html, report.json (the figures, for tools and
tests) and PNG plots in one directory."""

from __future__ import annotations

import dataclasses
import html
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from uav_corridor.bag.gaps import report_rows
from uav_corridor.mission.flightlog import FlightLog, Series
from uav_corridor.mission.metrics import FlightMetrics, truth_yaw, verdict_criteria
from uav_corridor.mission.node_table import node_rows
from uav_corridor.mission.vision_plots import PLOTS as VISION_PLOTS

PLOTS = {
    "trajectory.png": "The trajectory seen from above (x-y) and from the side (x-z), with the "
                      "corridor's walls, floor and ceiling: true path, estimate and setpoint.",
    "vision.png": "The vision's normalised offsets y_r and z_r against the truth of the "
                  "camera's position over time.",
    "velocity.png": "The estimated velocity (observer/Kalman) against the simulator's truth, "
                    "per axis.",
    "commands.png": "The commands sent to the vehicle: roll and pitch angles, yaw rate and "
                    "collective thrust, with the mission phases shaded.",
    **VISION_PLOTS,
}


@dataclass(frozen=True)
class ReportFiles:
    markdown: Path
    html: Path
    json: Path
    plots: tuple[Path, ...]
    frames: tuple[Path, ...]


def _fmt(value: float, unit: str = "", digits: int = 3) -> str:
    if not math.isfinite(value):
        return "n/a"
    return f"{value:.{digits}f}{(' ' + unit) if unit else ''}"


def metric_rows(m: FlightMetrics) -> list[tuple[str, str]]:
    rows = [("flight duration (sim time)", _fmt(m.duration_s, "s", 1))]
    rows += [(f"hover position RMS, {k}", _fmt(v * 100, "cm", 2))
             for k, v in m.hover_rms_m.items()]
    rows += [(f"position tracking RMS, {k}", _fmt(v * 100, "cm", 2))
             for k, v in m.tracking_rms_m.items() if math.isfinite(v)]
    rows += [
        ("corridor lateral RMS / half-width", _fmt(m.corridor_lateral_rms_frac * 100, "%", 1)),
        ("corridor vertical RMS / half-height",
         _fmt(m.corridor_vertical_rms_frac * 100, "%", 1)),
        ("vision y_r error, median", _fmt(m.vision_y_error_median)),
        ("vision z_r error, median", _fmt(m.vision_z_error_median)),
        ("vision estimates scored", str(m.vision_samples)),
        ("velocity estimate RMS error (3D)", _fmt(m.velocity_rms_m_s, "m/s")),
        ("closest approach to a wall/floor/ceiling", _fmt(m.closest_wall_m * 100, "cm", 1)),
        ("wall/ceiling contacts", str(m.contacts)),
        ("floor contacts (touchdowns)", str(m.floor_contacts)),
    ]
    v = m.vision_only
    if v is not None:
        cm = (lambda x: _fmt(x * 100, "cm", 1))  # noqa: E731
        rows += [
            ("vision only: from / to (sim time)", f"{_fmt(v.start_s, 's', 1)} / "
             f"{_fmt(v.end_s, 's', 1)}"),
            ("vision only: distance flown along the corridor", _fmt(v.distance_m, "m", 2)),
            ("vision only: estimate error RMS lateral / vertical / along",
             f"{cm(v.lateral_rms_m)} / {cm(v.vertical_rms_m)} / {cm(v.along_rms_m)}"),
            ("vision only: estimate error RMS yaw", _fmt(v.yaw_rms_deg, "deg", 2)),
            ("vision only: drift found at re-acquisition",
             f"{cm(v.drift_m)} ({_fmt(v.drift_fraction * 100, '%', 2)} of the distance)"),
            ("vision only: path against the plan RMS lateral / vertical",
             f"{cm(v.path_lateral_rms_m)} / {cm(v.path_vertical_rms_m)}"),
            ("vision only: closest approach to a wall/floor/ceiling", cm(v.closest_wall_m)),
            ("hand-over: estimate step / speed deviation added",
             f"{cm(v.handover_step_m)} / {_fmt(v.handover_velocity_m_s, 'm/s', 2)}"),
            ("re-acquisition: estimate step / speed deviation added",
             f"{cm(v.reacquire_step_m)} / {_fmt(v.reacquire_velocity_m_s, 'm/s', 2)}"),
        ]
    return rows


def _shade_phases(ax: object, log: FlightLog) -> None:
    colours = {"takeoff": "#dde", "hover": "#ded", "corridor": "#edd", "landing": "#eed"}
    for span in log.phases:
        key = next((k for k in colours if span.name.startswith(k)), None)
        if key:
            ax.axvspan(span.start_s - log.start_s, span.end_s - log.start_s,
                       color=colours[key], alpha=0.5, lw=0)


def plot_all(log: FlightLog, out_dir: Path, metrics: FlightMetrics | None = None,
             truth_orientation: Series | None = None) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    c = log.corridor
    t0 = log.start_s

    fig, (top, side) = plt.subplots(2, 1, figsize=(10, 7), sharex=True)
    ends = c.to_world(np.array([[0.0, 0.0, 0.0], [c.length_m, 0.0, 0.0]]))
    for sign in (1, -1):
        wall = c.to_world(np.array([[0.0, sign * c.half_width_m, 0.0],
                                    [c.length_m, sign * c.half_width_m, 0.0]]))
        top.plot(wall[:, 0], wall[:, 1], "k-", lw=2)
        level = c.origin_m[2] + sign * c.half_height_m
        side.plot(ends[:, 0], [level, level], "k-", lw=2)
    for series, style, label in ((log.setpoint_position, "g--", "setpoint"),
                                 (log.estimate_position, "b-", "estimate"),
                                 (log.truth_position, "r-", "truth")):
        if len(series):
            top.plot(series.values[:, 0], series.values[:, 1], style, lw=1, label=label)
            side.plot(series.values[:, 0], series.values[:, 2], style, lw=1, label=label)
    top.set_ylabel("y world [m]")
    top.set_title("from above")
    top.axis("equal")
    top.legend(loc="upper left")
    side.set_xlabel("x world [m]")
    side.set_ylabel("z world [m]")
    side.set_title("from the side")
    fig.tight_layout()
    paths.append(_save(fig, out_dir / "trajectory.png"))

    fig, axes = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    truth = c.to_corridor(log.truth_position.values) if len(log.truth_position) else None
    for k, (ax, name, half) in enumerate(zip(axes, ("y_r", "z_r"),
                                             (c.half_width_m, c.half_height_m), strict=True)):
        if truth is not None:
            inside = (truth[:, 0] >= 0) & (truth[:, 0] <= c.length_m)
            tt = np.where(inside, log.truth_position.t_s - t0, np.nan)
            ax.plot(tt, truth[:, k + 1] / half, "r-", lw=1, label="truth")
        if len(log.vision_offsets):
            ax.plot(log.vision_offsets.t_s - t0, log.vision_offsets.values[:, k], "b.", ms=2,
                    label="vision")
        _shade_phases(ax, log)
        ax.set_ylabel(name)
        ax.legend(loc="upper right")
    axes[-1].set_xlabel("time [s]")
    fig.tight_layout()
    paths.append(_save(fig, out_dir / "vision.png"))

    fig, axes = plt.subplots(3, 1, figsize=(10, 7), sharex=True)
    for k, ax in enumerate(axes):
        if len(log.truth_velocity):
            ax.plot(log.truth_velocity.t_s - t0, log.truth_velocity.values[:, k], "r-", lw=1,
                    label="truth")
        if len(log.estimate_velocity):
            ax.plot(log.estimate_velocity.t_s - t0, log.estimate_velocity.values[:, k], "b-",
                    lw=0.8, label="estimate")
        _shade_phases(ax, log)
        ax.set_ylabel(f"v{'xyz'[k]} [m/s]")
    axes[0].legend(loc="upper right")
    axes[-1].set_xlabel("time [s]")
    fig.tight_layout()
    paths.append(_save(fig, out_dir / "velocity.png"))

    fig, axes = plt.subplots(4, 1, figsize=(10, 8), sharex=True)
    labels = ("roll [deg]", "pitch [deg]", "yaw rate [deg/s]", "thrust [0-1]")
    scale = (180 / math.pi, 180 / math.pi, 180 / math.pi, 1.0)
    for k, ax in enumerate(axes):
        if len(log.commands):
            ax.plot(log.commands.t_s - t0, log.commands.values[:, k] * scale[k], "k-", lw=0.8)
        _shade_phases(ax, log)
        ax.set_ylabel(labels[k])
    axes[-1].set_xlabel("time [s]")
    fig.tight_layout()
    paths.append(_save(fig, out_dir / "commands.png"))
    if metrics is not None and metrics.vision_only is not None:
        from uav_corridor.mission.vision_plots import plot_vision_only

        paths += plot_vision_only(log, metrics.vision_only, truth_yaw(truth_orientation),
                                  out_dir, _save)
    return paths


def _save(fig: object, path: Path) -> Path:
    import matplotlib.pyplot as plt

    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def write_report(log: FlightLog, metrics: FlightMetrics, out_dir: Path,
                 frames: Sequence[tuple[float, np.ndarray]] = (), title: str = "Flight report",
                 notes: Sequence[str] = (), truth_orientation: Series | None = None
                 ) -> ReportFiles:
    """Write report.md, report.html, the plots and the annotated camera frames."""
    import cv2

    out_dir.mkdir(parents=True, exist_ok=True)
    plots = plot_all(log, out_dir, metrics, truth_orientation)
    frame_paths = []
    for i, (t_s, image) in enumerate(frames):
        path = out_dir / f"frame_{i}_{t_s - log.start_s:06.2f}s.png"
        cv2.imwrite(str(path), image)
        frame_paths.append(path)
    criteria = verdict_criteria(metrics)
    complete = all(c.passed for c in criteria)
    verdict = "mission complete" if complete else "mission failed: " + ", ".join(
        c.name for c in criteria if not c.passed)

    md = [f"# {title}", "", f"**Verdict: {verdict}**", ""]
    md += ["| criterion | value | limit | |", "| --- | --- | --- | --- |"]
    md += [f"| {c.name} | {_fmt(c.value, c.unit)} | {_fmt(c.limit, c.unit)} | "
           f"{'pass' if c.passed else 'FAIL'} |" for c in criteria]
    md += ["", "## Metrics", "", "| metric | value |", "| --- | --- |"]
    rows = metric_rows(metrics) + report_rows(log.node_figures.get("bag_recorder", {}))
    md += [f"| {k} | {v} |" for k, v in rows]
    figures = node_rows(log.node_figures)
    if figures:
        md += ["", "## Nodes (last /diagnostics)", "", "| node | figure | value | unit |",
               "| --- | --- | --- | --- |"]
        md += [f"| {n} | {k} | {v} | {u} |" for n, k, v, u in figures]
    md += ["", "## Plots", ""]
    for path in plots:
        md += [f"![{path.stem}]({path.name})", "", PLOTS[path.name], ""]
    if frame_paths:
        md += ["## Camera frames", "", "Segments by class, the vanishing point and the four "
               "principal corridor lines drawn by the vision pipeline.", ""]
        md += [f"![{p.stem}]({p.name})" for p in frame_paths] + [""]
    if notes:
        md += ["## Notes", ""] + [f"- {n}" for n in notes] + [""]
    md_path = out_dir / "report.md"
    md_path.write_text("\n".join(md))
    json_path = out_dir / "report.json"
    json_path.write_text(json.dumps({
        "verdict": verdict, "complete": complete,
        "criteria": [{"name": c.name, "value": c.value, "limit": c.limit, "unit": c.unit,
                      "passed": c.passed} for c in criteria],
        "metrics": dataclasses.asdict(metrics),
        "vision_only_drift_fraction": metrics.vision_only.drift_fraction
        if metrics.vision_only is not None else None, "notes": list(notes)}, indent=2,
        default=float, allow_nan=True))

    def table(rows: list[tuple[str, ...]], head: tuple[str, ...]) -> str:
        cells = "".join(f"<th>{html.escape(h)}</th>" for h in head)
        body = "".join("<tr>" + "".join(f"<td>{html.escape(v)}</td>" for v in row) + "</tr>"
                       for row in rows)
        return f"<table><tr>{cells}</tr>{body}</table>"

    crit_rows = [(c.name, _fmt(c.value, c.unit), _fmt(c.limit, c.unit),
                  "pass" if c.passed else "FAIL") for c in criteria]
    parts = [f"<h1>{html.escape(title)}</h1>", f"<p><b>Verdict: {html.escape(verdict)}</b></p>",
             table(crit_rows, ("criterion", "value", "limit", "")), "<h2>Metrics</h2>",
             table(rows, ("metric", "value"))]
    if figures:
        parts.append("<h2>Nodes (last /diagnostics)</h2>")
        for node in sorted({n for n, *_ in figures}):
            parts += [f"<h3>{html.escape(node)}</h3>", table(
                [(k, v, u) for n, k, v, u in figures if n == node], ("figure", "value", "unit"))]
    parts.append("<h2>Plots</h2>")
    for path in plots:
        parts.append(f'<figure><img src="{path.name}"><figcaption>'
                     f"{html.escape(PLOTS[path.name])}</figcaption></figure>")
    parts += [f'<img src="{p.name}" width="320">' for p in frame_paths]
    parts += [f"<p>{html.escape(n)}</p>" for n in notes]
    style = ("body{font-family:sans-serif;max-width:1000px;margin:auto}table{border-collapse:"
             "collapse}td,th{border:1px solid #999;padding:2px 8px}img{max-width:100%}")
    html_path = out_dir / "report.html"
    html_path.write_text(f"<!doctype html><html><head><meta charset='utf-8'><title>"
                         f"{html.escape(title)}</title><style>{style}</style></head><body>"
                         + "".join(parts) + "</body></html>")
    return ReportFiles(md_path, html_path, json_path, tuple(plots), tuple(frame_paths))
