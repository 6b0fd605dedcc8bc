"""Shared fixtures of the vision tests: the project's 320x240 camera and cached renders."""

from __future__ import annotations

from functools import cache

import pytest

from uav_corridor.common.camera_model import CameraModel
from uav_corridor.util.paths import config_file
from uav_corridor.vision import CorridorEstimator
from uav_corridor.vision.synthetic import SyntheticFrame, render_corridor


@cache
def project_camera() -> CameraModel:
    return CameraModel.load(config_file("camera.yaml"))


@cache
def rendered(y_m: float = 0.0, z_m: float = 0.0, roll_rad: float = 0.0,
             pitch_rad: float = 0.0, yaw_rad: float = 0.0, noise: str = "moderate",
             seed: int = 0) -> SyntheticFrame:
    """A synthetic frame of the project camera, rendered once per test session."""
    return render_corridor(project_camera(), y_m=y_m, z_m=z_m, roll_rad=roll_rad,
                           pitch_rad=pitch_rad, yaw_rad=yaw_rad, noise=noise, seed=seed)


@pytest.fixture
def camera() -> CameraModel:
    return project_camera()


@pytest.fixture
def estimator(camera: CameraModel) -> CorridorEstimator:
    return CorridorEstimator(camera)


@pytest.fixture
def render():
    """`render(y_m=..., yaw_rad=..., noise=...)`: a cached synthetic frame (project camera)."""
    return rendered


@cache
def cluttered(n: int, seed: int) -> tuple:
    """`n` cluttered validation cases of `seed` with their frames (project camera), rendered
    once per test session."""
    from uav_corridor.vision.validation import cluttered_cases, render_case

    cases = cluttered_cases(n, seed)
    return tuple((case, render_case(project_camera(), case)) for case in cases)
