"""Validation reports: the synthetic runs of `uav-corridor validate` as a markdown table and
PNG plots, and the York Urban scores as text and markdown."""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

import numpy as np

from uav_corridor.common.camera_model import CameraModel
from uav_corridor.vision.estimator import CorridorEstimator
from uav_corridor.vision.params import EstimatorParams
from uav_corridor.vision.types import FailureReason
from uav_corridor.vision.validation import (
    WRONG_OFFSET,
    CaseResult,
    Summary,
    cluttered_cases,
    random_cases,
    run_case,
    summarise,
    sweep_cases,
    sweep_value,
)
from uav_corridor.vision.yud import YudImageScore, YudSummary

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


# --- cluttered corridors (issue 14) -----------------------------------------------------------

_REASONS = (FailureReason.NO_PRINCIPAL_LINE, FailureReason.INCONSISTENT_CROSS_SECTION,
            FailureReason.AMBIGUOUS_CROSS_SECTION, FailureReason.NO_FINITE_VP,
            FailureReason.NO_MANHATTAN_FRAME, FailureReason.TOO_FEW_SEGMENTS)
#: confidence bins of the confidence-against-error table
CONFIDENCE_BINS = (0.0, 0.6, 0.8, 0.9, 0.95, 0.99, 1.0)


@dataclass(frozen=True)
class ClutterRun:
    label: str                    # e.g. "tuning (seed 1)", "held out (seed 2)"
    size: tuple[int, int]
    results: list[CaseResult]


def run_cluttered(camera: CameraModel, params: EstimatorParams | None, cases: int,
                  seeds: Sequence[tuple[str, int]], sizes: Sequence[tuple[int, int]],
                  cache: Path | None = None, progress: TextIO | None = None
                  ) -> list[ClutterRun]:
    """Every (label, seed) set of `cases` cluttered frames at every size (the camera scaled
    to it); renderings go through `cache` when given."""
    runs = []
    for size in sizes:
        estimator = CorridorEstimator(camera.scaled(*size), params)
        for label, seed in seeds:
            if progress is not None:
                print(f"validate: cluttered {label}, {size[0]}x{size[1]} ({cases} frames)",
                      file=progress, flush=True)
            runs.append(ClutterRun(label, size, [run_case(estimator, case, cache=cache)
                                                 for case in cluttered_cases(cases, seed)]))
    return runs


_CLUTTER_HEAD = ("| set | size | frames | ok | y_r err. median | p90 | wrong | z_r err. median "
                 "| p90 | wrong | wrong (y_r or z_r) | ms median |\n|" + " --- |" * 12)


def clutter_table(runs: Sequence[ClutterRun]) -> str:
    """Median and p90 of |y_r| and |z_r| errors over the frames reported ok; wrong = ok
    with an error above WRONG_OFFSET, over all frames."""
    lines = [_CLUTTER_HEAD]
    for run in runs:
        s = summarise(run.results)
        lines.append(
            f"| {run.label} | {run.size[0]}x{run.size[1]} | {s.n} | {100 * s.ok_rate:.1f}% | "
            f"{s.median_abs_y:.4f} | {s.p90_abs_y:.4f} | {100 * s.wrong_y_rate:.1f}% | "
            f"{s.median_abs_z:.4f} | {s.p90_abs_z:.4f} | {100 * s.wrong_z_rate:.1f}% | "
            f"{100 * s.wrong_rate:.1f}% | {s.median_ms:.2f} |")
    return "\n".join(lines)


def confidence_table(runs: Sequence[ClutterRun]) -> str:
    """Per confidence bin (all sets together): frames with a cross-section hypothesis (ok
    or not), the share reported ok, the share whose best hypothesis is off by more than
    WRONG_OFFSET, and the median of its max(|y_r err.|, |z_r err.|)."""
    pooled = [r for run in runs for r in run.results if math.isfinite(r.confidence)]
    lines = [f"| confidence | frames | ok | best hypothesis off by > {WRONG_OFFSET:.1f} | "
             "its max abs error, median |",
             "| --- | --- | --- | --- | --- |"]
    for lo, hi in itertools.pairwise(CONFIDENCE_BINS):
        group = [r for r in pooled if lo <= r.confidence < hi or (hi == 1.0 and
                                                                 r.confidence == 1.0)]
        if not group:
            continue
        err = np.array([r.hypothesis_error for r in group])
        finite = err[np.isfinite(err)]
        lines.append(f"| {lo:.2f} - {hi:.2f} | {len(group)} | "
                     f"{100 * np.mean([r.ok for r in group]):.0f}% | "
                     f"{100 * np.mean(finite > WRONG_OFFSET) if len(finite) else 0:.1f}% | "
                     f"{np.median(finite) if len(finite) else math.nan:.4f} |")
    return "\n".join(lines)


def clutter_failures(runs: Sequence[ClutterRun], limit: int = 15) -> str:
    """The wrong answers (ok, error above WRONG_OFFSET) with their cases."""
    bad = [(run, r) for run in runs for r in run.results if r.wrong]
    if not bad:
        return "none"
    lines = ["| set | size | clutter seed | y_r | z_r | confidence | y_r err. | z_r err. |",
             "|" + " --- |" * 8]
    for run, r in bad[:limit]:
        lines.append(f"| {run.label} | {run.size[0]}x{run.size[1]} | {r.case.clutter_seed} | "
                     f"{r.case.y_r:+.2f} | {r.case.z_r:+.2f} | {r.confidence:.2f} | "
                     f"{r.y_error:+.3f} | {r.z_error:+.3f} |")
    return "\n".join(lines)


def reasons_table(runs: Sequence[ClutterRun]) -> str:
    """Why frames were not ok, per set."""
    lines = ["| set | size | " + " | ".join(r.value for r in _REASONS) + " |",
             "|" + " --- |" * (2 + len(_REASONS))]
    for run in runs:
        counts = [sum(r.reason is reason for r in run.results) for reason in _REASONS]
        lines.append(f"| {run.label} | {run.size[0]}x{run.size[1]} | " +
                     " | ".join(str(c) for c in counts) + " |")
    return "\n".join(lines)


CLUTTER_DESCRIPTION = (
    "Each frame a corridor of its own: half-width 0.9-1.6 m, half-height 1.1-1.5 m, doors "
    "(some open, some with the leaf in the corridor), baseboards, cornices, handrails, "
    "wainscots, posters, cable trays, tiled / checkered / plain floors with border stripes, "
    "light strips or lamps, shadows; offsets to +-0.8, yaw +-15 deg, pitch and roll +-10 "
    "deg; blur 0.3-1.4 px, noise 1-10 grey levels, JPEG 40-95.")
PYBULLET_DESCRIPTION = (
    "Corridors of the team's simulator rendered by PyBullet (tools/bench/vision.py "
    "`pybullet_frames`): half-width 0.9-1.6 m, half-height 1.1-1.5 m, doors, baseboards, "
    "tiles and lights varied; offsets to +-0.7, yaw +-15 deg, pitch and roll +-10 deg, "
    "moderate noise.")


def write_clutter(runs: Sequence[ClutterRun], out: Path, command: str,
                  description: str | None = None) -> Path:
    """clutter.md and clutter_confidence.png, clutter_errors.png in `out` (`description`
    replaces that of the cluttered set)."""
    plot_clutter(runs, out / "clutter_confidence.png", out / "clutter_errors.png")
    intro = description or CLUTTER_DESCRIPTION
    parts = ["# Corridor vision: cluttered corridors (issue 14)\n",
             f"Made by `{command}`. {intro} Errors over the frames reported ok; *wrong* = ok "
             f"with an error above {WRONG_OFFSET}, over all frames.\n", clutter_table(runs),
             "",
             "## Confidence against error (all sets)\n", confidence_table(runs), "",
             "![confidence](clutter_confidence.png)\n", "![errors](clutter_errors.png)\n",
             "## Why frames were not ok\n", reasons_table(runs), "",
             "## Wrong answers\n", clutter_failures(runs), ""]
    path = out / "clutter.md"
    path.write_text("\n".join(parts))
    return path


def plot_clutter(runs: Sequence[ClutterRun], confidence_png: Path, errors_png: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    for run in runs:
        pts = [(r.confidence, r.hypothesis_error) for r in run.results
               if math.isfinite(r.confidence) and math.isfinite(r.hypothesis_error)]
        if pts:
            c, e = np.array(pts).T
            ax.scatter(c, e, s=10, alpha=0.6, label=f"{run.label} {run.size[0]}x{run.size[1]}")
    ax.axhline(WRONG_OFFSET, color="r", lw=1, ls="--", label=f"wrong (> {WRONG_OFFSET})")
    ax.set_yscale("log")
    ax.set_xlabel("confidence of the best cross-section")
    ax.set_ylabel("its max(|y_r err.|, |z_r err.|)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(confidence_png, dpi=90)
    plt.close(fig)
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8))
    for ax, name in zip(axes, ("y_error", "z_error"), strict=True):
        for run in runs:
            err = np.sort([abs(getattr(r, name)) for r in run.results if r.ok])
            if len(err):
                ax.plot(err, np.arange(1, len(err) + 1) / len(run.results),
                        label=f"{run.label} {run.size[0]}x{run.size[1]}")
        ax.set_xscale("log")
        ax.set_xlabel(f"|{name[0]}_r error| (frames reported ok)")
        ax.set_ylabel("fraction of all frames")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(errors_png, dpi=90)
    plt.close(fig)
