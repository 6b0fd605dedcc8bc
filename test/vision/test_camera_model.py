"""CameraModel extensions used by the pipeline and the nodes."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from uav_corridor.vision import CameraModel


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
