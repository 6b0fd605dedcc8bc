"""Validation reports: the synthetic runs of `uav-corridor validate` as a markdown table and
PNG plots, and the York Urban scores as text and markdown."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

import numpy as np

from uav_corridor.common.camera_model import CameraModel
from uav_corridor.vision.estimator import CorridorEstimator
from uav_corridor.vision.types import EstimatorParams
from uav_corridor.vision.validation import (
    CaseResult,
    Summary,
    YudImageScore,
    YudSummary,
    random_cases,
    run_case,
    summarise,
    sweep_cases,
    sweep_value,
)

#: the attitude envelope of the issue (+-30 deg yaw, +-20 deg pitch and roll), wider offsets
FULL_ENVELOPE = {"y_max": 0.8, "z_max": 0.7, "yaw_max_rad": math.radians(30),
                 "pitch_max_rad": math.radians(20), "roll_max_rad": math.radians(20)}


@dataclass(frozen=True)
class ValidationRun:
    nominal: list[CaseResult]     # nominal envelope, moderate noise
    full: list[CaseResult]        # full envelope, moderate noise
    sweeps: dict[str, list[CaseResult]]


def run_all(camera: CameraModel, params: EstimatorParams | None, cases: int, per_point: int,
            seed: int, progress: TextIO | None = None) -> ValidationRun:
    estimator = CorridorEstimator(camera, params)
    groups = {"nominal": random_cases(cases, seed),
              "full": random_cases(cases, seed + 1, **FULL_ENVELOPE)}
    groups |= {f"sweep {k}": v for k, v in sweep_cases(seed, per_point).items()}
    done: dict[str, list[CaseResult]] = {}
    for name, group in groups.items():
        if progress is not None:
            print(f"validate: {name} ({len(group)} frames)", file=progress, flush=True)
        done[name] = [run_case(estimator, case) for case in group]
    sweeps = {k.removeprefix("sweep "): v for k, v in done.items() if k.startswith("sweep ")}
    return ValidationRun(done["nominal"], done["full"], sweeps)


def _row(name: str, s: Summary) -> str:
    return (f"| {name} | {s.n} | {100 * s.success_rate:.1f}% | {100 * s.ok_rate:.1f}% | "
            f"{s.median_rotation_deg:.3f} | {s.p90_rotation_deg:.3f} | {s.median_vp_px:.2f} | "
            f"{s.median_abs_y:.4f} | {s.p90_abs_y:.4f} | {s.median_abs_z:.4f} | "
            f"{s.p90_abs_z:.4f} | {s.median_ms:.2f} |")


_HEAD = ("| set | frames | success | ok | rot. err. median deg | p90 deg | VP err. median px | "
         "abs y_r err. median | p90 | abs z_r err. median | p90 | ms median |\n"
         "|" + " --- |" * 12)


def envelope_table(run: ValidationRun) -> str:
    return "\n".join([_HEAD, _row("nominal envelope, moderate noise", summarise(run.nominal)),
                      _row("full envelope, moderate noise", summarise(run.full))])


def sweep_table(name: str, results: Sequence[CaseResult]) -> str:
    values = sorted({sweep_value(name, r.case) for r in results},
                    key=lambda v: (isinstance(v, str), v if not isinstance(v, str) else
                                   ("none", "low", "moderate", "high").index(v)))
    lines = [_HEAD.replace("| set |", f"| {name} |")]
    for value in values:
        group = [r for r in results if sweep_value(name, r.case) == value]
        label = value if isinstance(value, str) else f"{value:+.2f}"
        lines.append(_row(label, summarise(group)))
    return "\n".join(lines)


def failures(results: Sequence[CaseResult], limit: int = 20) -> str:
    bad = [r for r in results if not r.success]
    if not bad:
        return "none"
    lines = ["| y_r | z_r | roll deg | pitch deg | yaw deg | ok | reason | rot. err. deg | "
             "y_r err. | z_r err. |", "|" + " --- |" * 10]
    for r in bad[:limit]:
        c = r.case
        lines.append(f"| {c.y_r:+.2f} | {c.z_r:+.2f} | {math.degrees(c.roll_rad):+.1f} | "
                     f"{math.degrees(c.pitch_rad):+.1f} | {math.degrees(c.yaw_rad):+.1f} | "
                     f"{r.ok} | {r.reason.value if r.reason else '-'} | "
                     f"{r.rotation_error_deg:.2f} | "
                     f"{r.y_error:+.3f} | {r.z_error:+.3f} |")
    return "\n".join(lines)


def write(run: ValidationRun, out: Path, camera: CameraModel) -> Path:
    """validation.md and one PNG per sweep in `out`; returns the markdown's path."""
    parts = [f"# Corridor vision: synthetic validation\n\nCamera {camera.width}x{camera.height}"
             f", fx {camera.fx:.1f} px. Success = ok, rotation error < 3 deg and both offset "
             "errors < 0.15. Error medians over the frames reported ok.\n",
             "## Random cases\n", envelope_table(run), "",
             "Nominal envelope: |y_r| <= 0.6, |z_r| <= 0.5, |yaw| <= 15 deg, |pitch|, |roll| "
             "<= 10 deg. Full envelope: |y_r| <= 0.8, |z_r| <= 0.7, |yaw| <= 30 deg, |pitch|, "
             "|roll| <= 20 deg.\n", "### Failures (full envelope)\n",
             failures(run.full), ""]
    for name, results in run.sweeps.items():
        png = out / f"sweep_{name}.png"
        plot_sweep(name, results, png)
        parts += [f"## Sweep: {name}\n", sweep_table(name, results), "",
                  f"![{name}]({png.name})", ""]
    path = out / "validation.md"
    path.write_text("\n".join(parts))
    return path


def plot_sweep(name: str, results: Sequence[CaseResult], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = ("none", "low", "moderate", "high")
    raw = [sweep_value(name, r.case) for r in results]
    x = np.array([labels.index(v) if isinstance(v, str) else v for v in raw], float)
    panels = (("rotation error [deg]", [r.rotation_error_deg for r in results]),
              ("VP error [px]", [r.vp_error_px for r in results]),
              ("|y_r error|", [abs(r.y_error) for r in results]),
              ("|z_r error|", [abs(r.z_error) for r in results]))
    fig, axes = plt.subplots(1, 4, figsize=(16, 3.6))
    for ax, (title, values) in zip(axes, panels, strict=True):
        v = np.array(values, float)
        ax.scatter(x, v, s=12, alpha=0.6)
        xs = np.unique(x)
        med = [np.nanmedian(v[x == u]) if np.isfinite(v[x == u]).any() else np.nan
               for u in xs]
        ax.plot(xs, med, "k-", lw=1.5, label="median")
        ax.set_title(title)
        ax.set_xlabel(name)
        if isinstance(raw[0], str):
            ax.set_xticks(range(len(labels)), labels)
        ax.grid(alpha=0.3)
    axes[0].legend()
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def yud_text(s: YudSummary) -> str:
    return (f"York Urban: {s.images} images, {s.directions} directions: mean "
            f"{s.mean_deg:.2f} deg, median {s.median_deg:.2f} deg, under 3 deg "
            f"{100 * s.under_3:.1f}%, under 5 deg {100 * s.under_5:.1f}%, under 10 deg "
            f"{100 * s.under_10:.1f}%; median {s.median_ms:.1f} ms per image")


def yud_markdown(scores: Sequence[YudImageScore], s: YudSummary) -> str:
    lines = ["# Corridor vision: York Urban rotation scores\n", yud_text(s), "",
             "| image | errors deg (per truth direction) | ok | reason | ms |",
             "| --- | --- | --- | --- | --- |"]
    lines += [f"| {x.image} | {', '.join(f'{e:.2f}' for e in x.errors_deg)} | {x.ok} | "
              f"{x.reason.value if x.reason else '-'} | {x.ms:.1f} |" for x in scores]
    return "\n".join(lines) + "\n"
