"""CameraModel extensions used by the pipeline and the nodes."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uav_corridor.common.camera_model import CameraInfoError, CameraModel


@settings(max_examples=50, deadline=None)
@given(st.floats(50, 2000), st.floats(50, 2000), st.floats(-100, 800), st.floats(-100, 600),
       st.lists(st.tuples(st.floats(-2000, 2000), st.floats(-2000, 2000)), min_size=1,
                max_size=20))
def test_normalise_and_denormalise_are_inverse(fx: float, fy: float, cx: float, cy: float,
                                               pixels: list) -> None:
    cam = CameraModel(fx, fy, cx, cy, 640, 480)
    px = np.array(pixels, float)
    xy = cam.normalise(px)
    assert np.allclose(cam.denormalise(xy), px, atol=1e-6)
    assert np.allclose(xy[:, 0], (px[:, 0] - cx) / fx)


def test_normalised_points_project_back_through_the_model() -> None:
    cam = CameraModel(300.0, 310.0, 320.0, 240.0, 640, 480)
    pts = np.array([[0.1, -0.2, 1.0], [0.5, 0.3, 2.0]])
    px = cam.project(pts)
    assert np.allclose(cam.normalise(px), pts[:, :2] / pts[:, 2:3])


def test_undistort_pixels_honours_the_lens() -> None:
    cam = CameraModel(200.0, 200.0, 159.5, 119.5, 320, 240, (-0.3, 0.05, 0.0, 0.0, 0.0))
    corner = np.array([[5.0, 5.0]])
    centre = np.array([[159.5, 119.5]])
    assert np.allclose(cam.undistort_pixels(centre), centre, atol=1e-6)
    # barrel distortion pulled the corner in: undistorting pushes it out
    assert np.all(np.abs(cam.undistort_pixels(corner) - centre) > np.abs(corner - centre))


BASE = CameraModel(200.0, 200.0, 159.5, 119.5, 320, 240).to_camera_info_dict()


@pytest.mark.parametrize(("override", "match"), [
    ({"image_width": float("inf")}, "invalid camera_info"),
    ({"image_width": 1.7}, "integer"),
    ({"image_height": True}, "integer"),
    ({"camera_matrix": {"data": [10**400, 0, 1, 0, 1, 1, 0, 0, 1]}}, "invalid camera_info"),
    ({"camera_matrix": [200, 0, 1]}, "invalid camera_info"),
    ({"distortion_coefficients": [0.1, 0.2]}, "distortion"),
    ({"distortion_coefficients": {"data": [0.1] * 3}}, "distortion"),
    ({"distortion_model": "equidistant", "distortion_coefficients": {"data": [0.1] * 5}},
     "distortion"),
    ({"distortion_model": "fisheye9"}, "distortion model"),
])
def test_unusable_camera_info_is_a_camera_info_error(override: dict, match: str) -> None:
    with pytest.raises(CameraInfoError, match=match):
        CameraModel.from_camera_info_dict({**BASE, **override})


@pytest.mark.parametrize(("content", "match"), [
    (b"image_width: 320\n\xff\xfe\n", "UTF-8"),
    (b"camera_matrix: " + b"[" * 2000, "camera_info"),
    (b"a: [1, 2", "not valid YAML"),
    (b"- 1\n- 2\n", "mapping"),
])
def test_unreadable_camera_info_files(tmp_path, content: bytes, match: str) -> None:
    path = tmp_path / "camera.yaml"
    path.write_bytes(content)
    with pytest.raises(CameraInfoError, match=match):
        CameraModel.load(path)


def test_valid_lens_models_round_trip(tmp_path) -> None:
    for model, coeffs in (("plumb_bob", (0.1, -0.05, 0.001, 0.0, 0.01)),
                          ("rational_polynomial", (0.1,) * 8), ("equidistant", (0.01,) * 4)):
        cam = CameraModel(300.0, 300.0, 320.0, 240.0, 640, 480, coeffs, model)
        cam.save(tmp_path / "c.yaml")
        assert CameraModel.load(f"file://{tmp_path / 'c.yaml'}") == cam
        assert cam.undistort_pixels(np.array([[10.0, 10.0]])).shape == (1, 2)
    assert CameraModel(200.0, 200.0, 10.0, 10.0, np.int64(20), 20.0).width == 20
