"""Camera model choice of the vision nodes: CameraInfo, waiting, fallback, scaling."""

from __future__ import annotations

import pytest

from uav_corridor.camera.tracker import CameraModelTracker, FallbackCamera
from uav_corridor.common.camera_model import CameraModel

FALLBACK = FallbackCamera().model()
INFO = CameraModel(300.0, 300.0, 160.0, 120.0, 320, 240)


def test_fallback_defaults_match_the_package_camera_file() -> None:
    from uav_corridor.util.paths import config_file

    packaged = CameraModel.load(config_file("camera.yaml"))
    assert (FALLBACK.K == packaged.K).all()
    assert (FALLBACK.width, FALLBACK.height) == (packaged.width, packaged.height)


def test_waits_for_camera_info_then_falls_back() -> None:
    tracker = CameraModelTracker(FALLBACK, wait_s=1.0)
    assert tracker.model_for(320, 240, now_s=10.0) is None
    assert tracker.model_for(320, 240, now_s=10.9) is None
    assert tracker.model_for(320, 240, now_s=11.0) == FALLBACK
    assert tracker.source == "parameters"


def test_camera_info_wins_as_soon_as_it_arrives() -> None:
    tracker = CameraModelTracker(FALLBACK, wait_s=5.0)
    assert tracker.model_for(320, 240, 0.0) is None
    assert tracker.update(INFO)
    assert not tracker.update(INFO)  # unchanged
    assert tracker.model_for(320, 240, 0.1) == INFO
    assert tracker.current() == INFO
    assert tracker.source == "camera_info"


def test_models_are_scaled_to_the_image_size() -> None:
    tracker = CameraModelTracker(FALLBACK)
    model = tracker.model_for(640, 480, 0.0)
    assert (model.width, model.height, model.fx, model.cx) == (640, 480, 400.0, 319.5)
    assert tracker.current() == FALLBACK


def test_a_clock_reset_restarts_the_wait() -> None:
    tracker = CameraModelTracker(FALLBACK, wait_s=1.0)
    assert tracker.model_for(320, 240, 100.0) is None
    assert tracker.model_for(320, 240, 0.5) is None  # sim time restarted
    assert tracker.model_for(320, 240, 1.5) == FALLBACK


@pytest.mark.parametrize("field", ["fx", "fy"])
def test_fallback_rejects_bad_focal_lengths(field: str) -> None:
    with pytest.raises(ValueError, match="focal lengths must be positive"):
        FallbackCamera(**{field: -1.0}).model()
