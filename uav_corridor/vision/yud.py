"""Scoring the rotation on York Urban images (seed 2.2's real-image check).

York Urban (`../shared/data/yud-train`): the three estimated vanishing directions (the
columns of R_c_from_k) against the three ground-truth ones, sign-invariant, with the best of
the six assignments; a frame not found scores 90 deg on each direction.
"""

from __future__ import annotations

import itertools
import json
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from uav_corridor.common.camera_model import CameraModel
from uav_corridor.vision.estimator import CorridorEstimator
from uav_corridor.vision.params import EstimatorParams
from uav_corridor.vision.types import FailureReason


class ValidationError(Exception):
    """Validation input that cannot be used (missing or malformed truth file)."""

@dataclass(frozen=True)
class YudImageScore:
    image: str
    errors_deg: tuple[float, float, float]   # per ground-truth direction
    ok: bool
    reason: FailureReason | None
    ms: float


@dataclass(frozen=True)
class YudSummary:
    images: int
    directions: int
    mean_deg: float
    median_deg: float
    under_3: float
    under_5: float
    under_10: float
    median_ms: float


def direction_errors_deg(estimated: np.ndarray, truth: np.ndarray) -> tuple[float, ...]:
    """Per truth direction (rows of `truth`), the angle to its estimated direction (columns
    of `estimated`), sign-invariant, under the best one-to-one assignment."""
    cos = np.abs(np.asarray(truth, float) @ np.asarray(estimated, float))
    angles = np.degrees(np.arccos(np.clip(cos, 0.0, 1.0)))
    best = min(itertools.permutations(range(3)),
               key=lambda p: sum(angles[i, p[i]] for i in range(3)))
    return tuple(float(angles[i, best[i]]) for i in range(3))


def load_yud(directory: Path) -> list[dict]:
    truth_path = Path(directory) / "truth.json"
    try:
        entries = json.loads(truth_path.read_text())
    except OSError as exc:
        raise ValidationError(f"cannot read {truth_path}: {exc.strerror}") from None
    except json.JSONDecodeError as exc:
        raise ValidationError(f"{truth_path} is not valid JSON: {exc}") from None
    if not isinstance(entries, list) or not entries:
        raise ValidationError(f"{truth_path} must hold a non-empty list of images")
    return entries


def score_yud(directory: Path, params: EstimatorParams | None = None) -> list[YudImageScore]:
    """Score the rotation on every image listed in `directory/truth.json`."""
    directory = Path(directory)
    scores = []
    estimators: dict[tuple, CorridorEstimator] = {}
    for entry in load_yud(directory):
        try:
            name, (fx, fy, cx, cy), vps = entry["image"], entry["K"], entry["vps"]
        except (KeyError, TypeError, ValueError) as exc:
            raise ValidationError(f"malformed truth entry: {exc}") from None
        image = cv2.imread(str(directory / name), cv2.IMREAD_COLOR)
        if image is None:
            raise ValidationError(f"cannot read image {directory / name}")
        key = (fx, fy, cx, cy, image.shape[1], image.shape[0])
        if key not in estimators:
            estimators[key] = CorridorEstimator(
                CameraModel(fx, fy, cx, cy, image.shape[1], image.shape[0]), params)
        t0 = time.perf_counter()
        result = estimators[key].estimate_rotation(image)
        ms = 1e3 * (time.perf_counter() - t0)
        errors = (90.0, 90.0, 90.0) if result.rotation is None else \
            direction_errors_deg(result.rotation, np.asarray(vps, float))
        scores.append(YudImageScore(name, errors, result.ok, result.reason, ms))
    return scores


def summarise_yud(scores: Sequence[YudImageScore]) -> YudSummary:
    errors = np.array([e for s in scores for e in s.errors_deg])
    return YudSummary(
        images=len(scores), directions=len(errors), mean_deg=float(errors.mean()),
        median_deg=float(np.median(errors)), under_3=float(np.mean(errors < 3)),
        under_5=float(np.mean(errors < 5)), under_10=float(np.mean(errors < 10)),
        median_ms=float(np.median([s.ms for s in scores])))
