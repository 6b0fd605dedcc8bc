"""Numerical validation (seed 2.2) on synthetic corridors (York Urban: vision.yud).

Synthetic: cases (offset, attitude, noise, seed) rendered by `synthetic.render_corridor`,
estimated, compared with the exact truth. A case *succeeds* when the estimator says ok and
the answer is right: rotation error < `SUCCESS_ROTATION_DEG` and both offset errors <
`SUCCESS_OFFSET`. Medians of the errors are over the cases the estimator reported ok.
"""

from __future__ import annotations

import math
import time
import zlib
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import cv2
import numpy as np

from uav_corridor.common.camera_model import CameraModel
from uav_corridor.vision.clutter import random_clutter
from uav_corridor.vision.estimator import CorridorEstimator
from uav_corridor.vision.params import EstimatorParams
from uav_corridor.vision.synthetic import (
    NOISE_LEVELS,
    CorridorScene,
    Noise,
    SyntheticFrame,
    render_corridor,
    rotation_from_attitude,
)
from uav_corridor.vision.types import FailureReason

SUCCESS_ROTATION_DEG = 3.0
SUCCESS_OFFSET = 0.15
#: the seed of the cluttered set the parameters were tuned on (other seeds are held out)
TUNING_SEED = 1
#: an offset error above this on a frame reported ok is a *wrong answer* (issue 14)
WRONG_OFFSET = 0.2
#: the cluttered corridors of issue 14: half-width and half-height ranges (m)
CLUTTER_HALF_WIDTH_M = (0.9, 1.6)
CLUTTER_HALF_HEIGHT_M = (1.1, 1.5)


@dataclass(frozen=True)
class Case:
    """One synthetic frame: normalised offsets, attitude (rad), noise level and seed.

    `clutter_seed` >= 0 renders a cluttered corridor of random size drawn from that seed
    (`cluttered_scene`) instead of the standard one; `noise` "random" draws the blur, noise
    and JPEG quality from `seed` (`random_noise`)."""

    y_r: float = 0.0
    z_r: float = 0.0
    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    yaw_rad: float = 0.0
    noise: str = "moderate"
    seed: int = 0
    clutter_seed: int = -1


@dataclass(frozen=True)
class CaseResult:
    case: Case
    ok: bool
    reason: FailureReason | None
    rotation_error_deg: float   # nan when no rotation
    vp_error_px: float          # nan when no VP
    y_error: float              # estimate - truth, nan when no pose
    z_error: float
    ms: float
    confidence: float = math.nan  # the estimate's confidence (nan when none)
    #: max(|y_r err.|, |z_r err.|) of the best hypothesis, also when it was not confident
    #: enough to be ok (nan without one)
    hypothesis_error: float = math.nan

    @property
    def wrong(self) -> bool:
        """Reported ok with an offset error above `WRONG_OFFSET` (the dangerous case)."""
        return bool(self.ok and not (abs(self.y_error) <= WRONG_OFFSET
                                     and abs(self.z_error) <= WRONG_OFFSET))

    @property
    def success(self) -> bool:
        return bool(self.ok and self.rotation_error_deg < SUCCESS_ROTATION_DEG
                    and abs(self.y_error) < SUCCESS_OFFSET
                    and abs(self.z_error) < SUCCESS_OFFSET)


@dataclass(frozen=True)
class Summary:
    n: int
    ok_rate: float
    success_rate: float
    median_rotation_deg: float
    median_vp_px: float
    median_abs_y: float
    median_abs_z: float
    p90_rotation_deg: float
    p90_abs_y: float
    p90_abs_z: float
    median_ms: float
    wrong_rate: float = math.nan      # wrong answers (`CaseResult.wrong`) over all frames
    wrong_y_rate: float = math.nan    # ... counting only y_r, only z_r
    wrong_z_rate: float = math.nan


def rotation_error_deg(a: np.ndarray, b: np.ndarray) -> float:
    """Geodesic angle between two rotation matrices (degrees)."""
    cos = (float(np.trace(a.T @ b)) - 1.0) / 2.0
    return math.degrees(math.acos(min(1.0, max(-1.0, cos))))


def random_cases(n: int, seed: int = 0, *, y_max: float = 0.6, z_max: float = 0.5,
                 yaw_max_rad: float = math.radians(15), pitch_max_rad: float = math.radians(10),
                 roll_max_rad: float = math.radians(10), noise: str = "moderate") -> list[Case]:
    """Uniformly drawn cases (the nominal flight envelope by default)."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        y, z, roll, pitch, yaw = rng.uniform(-1.0, 1.0, 5) * \
            (y_max, z_max, roll_max_rad, pitch_max_rad, yaw_max_rad)
        out.append(Case(float(y), float(z), float(roll), float(pitch), float(yaw), noise,
                        seed * 100003 + i))
    return out


def cluttered_cases(n: int, seed: int = 0, *, offset_max: float = 0.8,
                    yaw_max_rad: float = math.radians(15),
                    tilt_max_rad: float = math.radians(10)) -> list[Case]:
    """Issue 14's evaluation set: each case a cluttered corridor of its own (random size and
    decor), offsets to +-`offset_max` of the half sizes, yaw to +-15 deg, pitch and roll to
    +-10 deg, random blur, noise and JPEG. Seeds of different `seed` values do not overlap
    (hold out a seed range to check that tuned parameters generalise)."""
    rng = np.random.default_rng(seed + 2**20)
    out = []
    for i in range(n):
        y, z = rng.uniform(-offset_max, offset_max, 2)
        roll, pitch = rng.uniform(-tilt_max_rad, tilt_max_rad, 2)
        yaw = rng.uniform(-yaw_max_rad, yaw_max_rad)
        key = seed * 100003 + i
        out.append(Case(float(y), float(z), float(roll), float(pitch), float(yaw), "random",
                        key, key))
    return out


def cluttered_scene(clutter_seed: int) -> tuple[CorridorScene, float]:
    """The cluttered corridor of a seed and the camera's distance from its entrance (m)."""
    rng = np.random.default_rng(clutter_seed)
    width = 2 * float(rng.uniform(*CLUTTER_HALF_WIDTH_M))
    height = 2 * float(rng.uniform(*CLUTTER_HALF_HEIGHT_M))
    length = float(rng.uniform(15.0, 30.0))
    x_m = float(rng.uniform(0.3, 5.0))
    clutter = random_clutter(rng, width, height, length, x_m, clutter_seed)
    return CorridorScene(width_m=width, height_m=height, length_m=length, clutter=clutter,
                         seed=clutter_seed), x_m


def random_noise(seed: int) -> Noise:
    """Blur 0.3-1.4 px, noise 1-10 grey levels and JPEG quality 40-95, from a seed."""
    rng = np.random.default_rng(seed + 2**21)
    return Noise(float(rng.uniform(0.3, 1.4)), float(rng.uniform(1.0, 10.0)),
                 int(rng.integers(40, 96)))


def sweep_cases(seed: int = 0, per_point: int = 3) -> dict[str, list[Case]]:
    """One-parameter sweeps (moderate noise unless noise is swept); the offsets that are not
    swept are jittered by up to +-0.1 so each point sees several positions."""
    rng = np.random.default_rng(seed)
    grid = {
        "y_r": [Case(y_r=float(v)) for v in np.linspace(-0.8, 0.8, 9)],
        "z_r": [Case(z_r=float(v)) for v in np.linspace(-0.8, 0.8, 9)],
        "yaw_deg": [Case(yaw_rad=math.radians(v)) for v in np.linspace(-30, 30, 7)],
        "pitch_deg": [Case(pitch_rad=math.radians(v)) for v in np.linspace(-20, 20, 9)],
        "roll_deg": [Case(roll_rad=math.radians(v)) for v in np.linspace(-20, 20, 9)],
        "noise": [Case(noise=v) for v in ("none", "low", "moderate", "high")],
    }
    sweeps: dict[str, list[Case]] = {}
    count = 0
    for name, cases in grid.items():
        sweeps[name] = []
        for case in cases:
            for _ in range(per_point):
                count += 1
                dy, dz = rng.uniform(-0.1, 0.1, 2)
                sweeps[name].append(replace(
                    case, y_r=case.y_r if name == "y_r" else float(case.y_r + dy),
                    z_r=case.z_r if name == "z_r" else float(case.z_r + dz),
                    seed=seed * 7919 + count))
    return sweeps


def render_case(camera: CameraModel, case: Case, scene: CorridorScene | None = None):
    """The `SyntheticFrame` of a case (its cluttered scene when it has a clutter seed)."""
    x_m = 0.5
    if scene is None and case.clutter_seed >= 0:
        scene, x_m = cluttered_scene(case.clutter_seed)
    scene = scene or CorridorScene()
    noise = random_noise(case.seed) if case.noise == "random" else NOISE_LEVELS[case.noise]
    return render_corridor(camera, y_m=case.y_r * scene.width_m / 2,
                           z_m=case.z_r * scene.height_m / 2, roll_rad=case.roll_rad,
                           pitch_rad=case.pitch_rad, yaw_rad=case.yaw_rad, x_m=x_m,
                           scene=scene, noise=noise, seed=case.seed)


def cached_frame(camera: CameraModel, case: Case, cache: Path | None = None
                 ) -> SyntheticFrame:
    """`render_case` through an optional directory of PNG renderings (`cache`/<size>/<case
    key>.png: read when there, else rendered and written); the truth is exact either way
    (it depends on the case only)."""
    if cache is None:
        return render_case(camera, case)
    path = Path(cache) / f"{camera.width}x{camera.height}_f{camera.fx:.1f}" / \
        f"{_case_key(case)}.png"
    image = cv2.imread(str(path), cv2.IMREAD_COLOR) if path.exists() else None
    if image is None or image.shape[:2] != (camera.height, camera.width):
        frame = render_case(camera, case)
        path.parent.mkdir(parents=True, exist_ok=True)
        cv2.imwrite(str(path), frame.image)
        return frame
    scene = cluttered_scene(case.clutter_seed)[0] if case.clutter_seed >= 0 else \
        CorridorScene()
    rotation = rotation_from_attitude(case.roll_rad, case.pitch_rad, case.yaw_rad)
    ahead = rotation[:, 0]
    vp = (float(camera.fx * ahead[0] / ahead[2] + camera.cx),
          float(camera.fy * ahead[1] / ahead[2] + camera.cy)) if ahead[2] > 1e-9 else None
    return SyntheticFrame(image, camera, rotation, vp, case.y_r, case.z_r,
                          case.y_r * scene.width_m / 2, case.z_r * scene.height_m / 2, scene)


def _case_key(case: Case) -> str:
    """A file name that changes with every field of the case."""
    digest = zlib.crc32(repr(case).encode())
    return f"c{case.clutter_seed}_s{case.seed}_{digest:08x}"


def run_case(estimator: CorridorEstimator, case: Case,
             scene: CorridorScene | None = None, cache: Path | None = None) -> CaseResult:
    """Render (or read from `cache`) a case, estimate and compare."""
    frame = render_case(estimator.camera, case, scene) if scene is not None else \
        cached_frame(estimator.camera, case, cache)
    return score_case(estimator, case, frame, frame.image)


def score_case(estimator: CorridorEstimator, case: Case, frame, image: np.ndarray
               ) -> CaseResult:
    """Estimate on `image` and compare with the truth of `frame` (a `SyntheticFrame`)."""
    t0 = time.perf_counter()
    result = estimator.estimate(image)
    ms = 1e3 * (time.perf_counter() - t0)
    rot = rotation_error_deg(result.rotation, frame.rotation) \
        if result.rotation is not None else math.nan
    vp = math.nan
    if result.vanishing_point is not None and frame.vanishing_point is not None:
        vp = math.dist(result.vanishing_point, frame.vanishing_point)
    y_err = result.lateral - frame.lateral if result.lateral is not None else math.nan
    z_err = result.vertical - frame.vertical if result.vertical is not None else math.nan
    best = result.hypotheses[0] if result.hypotheses else None
    hyp_err = max(abs(best[0] - frame.lateral), abs(best[1] - frame.vertical)) \
        if best is not None else math.nan
    return CaseResult(case, result.ok, result.reason, rot, vp, y_err, z_err, ms,
                      math.nan if result.confidence is None else float(result.confidence),
                      hyp_err)


def run_cases(camera: CameraModel, cases: Iterable[Case], params: EstimatorParams | None = None,
              scene: CorridorScene | None = None) -> list[CaseResult]:
    estimator = CorridorEstimator(camera, params)
    return [run_case(estimator, case, scene) for case in cases]


def summarise(results: Sequence[CaseResult]) -> Summary:
    ok = [r for r in results if r.ok]

    def stat(values: list[float], q: float) -> float:
        finite = [v for v in values if math.isfinite(v)]
        return float(np.percentile(finite, q)) if finite else math.nan

    n = max(1, len(results))
    return Summary(
        n=len(results), ok_rate=len(ok) / n, success_rate=sum(r.success for r in results) / n,
        median_rotation_deg=stat([r.rotation_error_deg for r in ok], 50),
        median_vp_px=stat([r.vp_error_px for r in ok], 50),
        median_abs_y=stat([abs(r.y_error) for r in ok], 50),
        median_abs_z=stat([abs(r.z_error) for r in ok], 50),
        p90_rotation_deg=stat([r.rotation_error_deg for r in ok], 90),
        p90_abs_y=stat([abs(r.y_error) for r in ok], 90),
        p90_abs_z=stat([abs(r.z_error) for r in ok], 90),
        median_ms=stat([r.ms for r in results], 50),
        wrong_rate=sum(r.wrong for r in results) / n,
        wrong_y_rate=sum(r.ok and not abs(r.y_error) <= WRONG_OFFSET for r in results) / n,
        wrong_z_rate=sum(r.ok and not abs(r.z_error) <= WRONG_OFFSET for r in results) / n)


def sweep_value(name: str, case: Case) -> float | str:
    """The swept quantity of a case, for tables and plots."""
    return {"y_r": case.y_r, "z_r": case.z_r, "yaw_deg": math.degrees(case.yaw_rad),
            "pitch_deg": math.degrees(case.pitch_rad), "roll_deg": math.degrees(case.roll_rad),
            "noise": case.noise}.get(name, math.nan)
