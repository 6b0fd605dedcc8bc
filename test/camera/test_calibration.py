"""camera_info URLs: file://, package://, plain paths, and clear errors."""

from __future__ import annotations

from pathlib import Path

import pytest

from uav_corridor.camera.calibration import load_camera_info, resolve_camera_info_url
from uav_corridor.common.camera_model import CameraInfoError, CameraModel
from uav_corridor.util.paths import config_file


def test_package_url_names_the_package_config() -> None:
    path = resolve_camera_info_url("package://uav_corridor/config/camera.yaml")
    assert path == config_file("camera.yaml")
    camera = load_camera_info("package://uav_corridor/config/camera.yaml")
    assert (camera.width, camera.height, camera.fx, camera.fy) == (320, 240, 200.0, 200.0)


@pytest.mark.parametrize("form", ["{}", "file://{}"])
def test_plain_paths_and_file_urls(tmp_path: Path, form: str) -> None:
    path = tmp_path / "cam.yaml"
    CameraModel(300.0, 310.0, 160.0, 120.0, 320, 240, (0.1, 0.0, 0.0, 0.0, 0.0)).save(path)
    camera = load_camera_info(form.format(path))
    assert (camera.fx, camera.fy, camera.distortion[0]) == (300.0, 310.0, 0.1)


@pytest.mark.parametrize(("url", "match"), [
    ("", "empty"), ("http://host/cam.yaml", "unsupported camera_info URL scheme"),
    ("package://uav_corridor", "names no file"),
    ("package://no_such_package_xyz/cam.yaml", "unknown package"),
])
def test_bad_urls_raise(url: str, match: str) -> None:
    with pytest.raises(CameraInfoError, match=match):
        resolve_camera_info_url(url)


def test_missing_file_raises(tmp_path: Path) -> None:
    with pytest.raises(CameraInfoError, match="cannot read camera_info"):
        load_camera_info(str(tmp_path / "missing.yaml"))
