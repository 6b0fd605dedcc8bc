"""Numerical validation targets (issue 3): synthetic accuracy and York Urban scores."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from uav_corridor.common.camera_model import CameraModel
from uav_corridor.util.paths import DataNotFoundError, require_shared_data
from uav_corridor.vision.report import FULL_ENVELOPE
from uav_corridor.vision.validation import Case, random_cases, run_cases, summarise, sweep_cases
from uav_corridor.vision.yud import (
    ValidationError,
    direction_errors_deg,
    load_yud,
    score_yud,
    summarise_yud,
)


def test_target_at_320x240_moderate_noise(camera: CameraModel) -> None:
    """Median rotation error <= 1 deg, median |y_r|, |z_r| error <= 0.05, success >= 95 %
    (fixed seed, the nominal flight envelope)."""
    results = run_cases(camera, random_cases(40, seed=11))
    s = summarise(results)
    assert camera.width == 320 and camera.height == 240
    assert all(r.case.noise == "moderate" for r in results)
    assert s.success_rate >= 0.95
    assert s.median_rotation_deg <= 1.0
    assert s.median_abs_y <= 0.05 and s.median_abs_z <= 0.05


@pytest.mark.slow
def test_full_attitude_envelope(camera: CameraModel) -> None:
    """+-30 deg yaw, +-20 deg pitch and roll: the Manhattan frame comes out right, and the
    offsets are right or declined (an ambiguous cross-section is not ok: issue 14)."""
    results = run_cases(camera, random_cases(40, seed=12, **FULL_ENVELOPE))
    s = summarise(results)
    assert all(r.rotation_error_deg < 2.0 for r in results if r.ok)
    assert s.ok_rate >= 0.9 and s.success_rate >= 0.9 and s.wrong_rate == 0.0
    assert s.median_rotation_deg <= 1.0


def test_summary_and_success_definition() -> None:
    from uav_corridor.vision.validation import CaseResult

    good = CaseResult(Case(), True, "", 0.2, 0.5, 0.01, -0.02, 3.0)
    bad_offset = CaseResult(Case(), True, "", 0.2, 0.5, 0.3, 0.0, 3.0)
    failed = CaseResult(Case(), False, "no finite VP", math.nan, math.nan, math.nan, math.nan,
                        2.0)
    s = summarise([good, bad_offset, failed])
    assert (good.success, bad_offset.success, failed.success) == (True, False, False)
    assert s.ok_rate == pytest.approx(2 / 3) and s.success_rate == pytest.approx(1 / 3)
    assert s.median_abs_y == pytest.approx(0.155)
    assert s.median_ms == pytest.approx(3.0)


def test_cases_are_seeded_and_in_their_envelope() -> None:
    a, b = random_cases(30, seed=3), random_cases(30, seed=3)
    assert a == b and a != random_cases(30, seed=4)
    assert all(abs(c.y_r) <= 0.6 and abs(math.degrees(c.yaw_rad)) <= 15 for c in a)
    sweeps = sweep_cases(seed=0, per_point=2)
    assert set(sweeps) == {"y_r", "z_r", "yaw_deg", "pitch_deg", "roll_deg", "noise"}
    assert {c.noise for c in sweeps["noise"]} == {"none", "low", "moderate", "high"}
    assert max(abs(math.degrees(c.yaw_rad)) for c in sweeps["yaw_deg"]) == pytest.approx(30)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31 - 1), st.lists(st.sampled_from([-1.0, 1.0]), min_size=3,
                                          max_size=3), st.permutations([0, 1, 2]))
def test_direction_errors_are_sign_and_order_invariant(seed: int, signs: list[float],
                                                       order: list[int]) -> None:
    truth = Rotation.random(random_state=seed).as_matrix()
    estimate = truth[:, order] * np.array(signs)
    assert max(direction_errors_deg(estimate, truth.T)) < 1e-5
    tilted = Rotation.from_rotvec([0.0, 0.0, math.radians(2.0)]).as_matrix() @ estimate
    errors = direction_errors_deg(tilted, truth.T)
    assert max(errors) == pytest.approx(2.0, abs=1e-6) or min(errors) < 2.0


def test_malformed_truth_files_are_reported(tmp_path) -> None:
    with pytest.raises(ValidationError, match="cannot read"):
        load_yud(tmp_path)
    (tmp_path / "truth.json").write_text("{not json")
    with pytest.raises(ValidationError, match="not valid JSON"):
        load_yud(tmp_path)
    (tmp_path / "truth.json").write_text("[]")
    with pytest.raises(ValidationError, match="non-empty list"):
        load_yud(tmp_path)
    (tmp_path / "truth.json").write_text('[{"image": "a.jpg"}]')
    with pytest.raises(ValidationError, match="malformed"):
        score_yud(tmp_path)


def _yud():
    try:
        return require_shared_data("yud-train")
    except DataNotFoundError as exc:
        pytest.skip(str(exc))


@pytest.mark.realdata
def test_york_urban_target() -> None:
    """>= 93 % of the 75 vanishing directions under 3 deg (Lu et al. 2017: about 92 %)."""
    s = summarise_yud(score_yud(_yud()))
    assert s.images == 25 and s.directions == 75
    assert s.under_3 >= 0.93
    assert s.median_deg < 1.1
    assert s.under_10 >= 0.97
