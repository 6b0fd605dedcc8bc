"""The synthetic corridor renderer and its ground truth."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uav_corridor.common.camera_model import CameraModel
from uav_corridor.vision.synthetic import (
    NOISE_LEVELS,
    R_C_FROM_K_LEVEL,
    CorridorScene,
    Noise,
    degrade,
    render_corridor,
    rotation_from_attitude,
)

SMALL = CameraModel(80.0, 80.0, 63.5, 47.5, 128, 96)


def test_level_camera_looks_along_the_corridor() -> None:
    r = rotation_from_attitude(0.0, 0.0, 0.0)
    assert np.array_equal(r, R_C_FROM_K_LEVEL)
    assert np.allclose(r[:, 0], [0, 0, 1]) and np.allclose(r[:, 2], [0, -1, 0])


@pytest.mark.parametrize(("roll", "pitch", "yaw", "check"), [
    (0.0, 0.0, 0.3, lambda r: r[0, 0] > 0),   # yaw left: the corridor axis is to the right
    (0.0, 0.2, 0.0, lambda r: r[1, 0] < 0),   # nose down: the corridor axis is higher up
    (0.2, 0.0, 0.0, lambda r: r[0, 2] < 0),   # bank right: "up" leans to the image left
])
def test_attitude_conventions(roll: float, pitch: float, yaw: float, check) -> None:
    r = rotation_from_attitude(roll, pitch, yaw)
    assert np.allclose(r.T @ r, np.eye(3)) and np.isclose(np.linalg.det(r), 1.0)
    assert check(r)


def test_truth_of_a_frame() -> None:
    frame = render_corridor(SMALL, y_m=0.5, z_m=-0.25, yaw_rad=0.2, pitch_rad=0.1)
    scene = CorridorScene()
    assert frame.lateral == pytest.approx(0.5 / (scene.width_m / 2))
    assert frame.vertical == pytest.approx(-0.25 / (scene.height_m / 2))
    ahead = frame.rotation[:, 0]
    expected = SMALL.project(ahead[None])[0]
    assert frame.vanishing_point == pytest.approx(tuple(expected))
    assert frame.image.shape == (96, 128, 3) and frame.image.dtype == np.uint8


def test_rendering_is_deterministic_and_seeded() -> None:
    a = render_corridor(SMALL, y_m=0.1, noise="moderate", seed=3).image
    b = render_corridor(SMALL, y_m=0.1, noise="moderate", seed=3).image
    c = render_corridor(SMALL, y_m=0.1, noise="moderate", seed=4).image
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    other_scene = render_corridor(SMALL, y_m=0.1, scene=CorridorScene(seed=9)).image
    assert not np.array_equal(render_corridor(SMALL, y_m=0.1).image, other_scene)


@pytest.mark.parametrize(("y_m", "z_m", "yaw_rad"), [(0.0, 0.0, 0.0), (0.4, -0.3, 0.15)])
def test_corner_edges_are_where_the_truth_projects_them(render, y_m: float, z_m: float,
                                                        yaw_rad: float) -> None:
    frame = render(y_m, z_m, 0.0, 0.0, yaw_rad, "none")
    img = frame.image.astype(float).mean(axis=2)
    cam, rot = frame.camera, frame.rotation
    origin = np.array([0.5, y_m, z_m])
    for ye, ze in ((-1.0, 1.25), (1.0, 1.25), (-1.0, -1.25), (1.0, -1.25)):
        across = []
        for x in np.arange(2.0, 6.0, 0.5):                   # points on the corner edge
            p = cam.project((rot @ (np.array([x, ye, ze]) - origin))[None])[0]
            q = cam.project((rot @ (np.array([x + 0.3, ye, ze]) - origin))[None])[0]
            if not (10 <= p[0] < cam.width - 10 and 10 <= p[1] < cam.height - 10):
                continue
            t = (q - p) / np.linalg.norm(q - p)
            n = np.array([-t[1], t[0]])                      # image normal of the edge

            def at(point: np.ndarray) -> float:
                u, v = np.round(point).astype(int)
                return float(img[v, u])

            across.append(abs(at(p + 2 * n) - at(p - 2 * n)))
        assert len(across) >= 3
        assert np.median(across) > 15


def test_camera_outside_the_corridor_is_refused() -> None:
    with pytest.raises(ValueError, match="outside the corridor"):
        render_corridor(SMALL, y_m=1.2)
    with pytest.raises(ValueError, match="unknown noise level"):
        render_corridor(SMALL, noise="extreme")
    with pytest.raises(ValueError, match="positive"):
        CorridorScene(width_m=0.0)


def test_noise_levels_degrade_more_and_more() -> None:
    clean = render_corridor(SMALL).image
    diffs = [np.abs(degrade(clean, NOISE_LEVELS[n], 0).astype(float) - clean).mean()
             for n in ("none", "low", "moderate", "high")]
    assert diffs[0] == 0.0
    assert diffs[1] < diffs[2] < diffs[3]
    with pytest.raises(ValueError, match="invalid noise"):
        Noise(jpeg_quality=120)


def test_distorted_camera_bends_the_image() -> None:
    lens = CameraModel(80.0, 80.0, 63.5, 47.5, 128, 96, (-0.3, 0.0, 0.0, 0.0, 0.0))
    a = render_corridor(SMALL, yaw_rad=0.1).image
    b = render_corridor(lens, yaw_rad=0.1).image
    assert np.abs(a.astype(float) - b).mean() > 3
    # the centre (no distortion there) is nearly the same
    assert np.abs(a[44:52, 60:68].astype(float) - b[44:52, 60:68]).mean() < 6
    assert math.isfinite(float(b.mean()))
