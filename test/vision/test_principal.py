"""De-rotation, principal corridor-edge lines per quadrant and the exact offsets."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uav_corridor.vision import PrincipalLineParams, Quadrant
from uav_corridor.vision.principal import derotate, fit_quadrants, offsets, reproject
from uav_corridor.vision.synthetic import rotation_from_attitude

W, H = 1.0, 1.25          # half-width and half-height of the test corridor [m]


def edge_angles(y: float, z: float, w: float = W, h: float = H) -> tuple[float, ...]:
    """True angles of the four edges (RC, RF, LC, LF) in the de-rotated image."""
    return (math.atan2(h - z, w + y), math.atan2(h + z, w + y), math.atan2(h - z, w - y),
            math.atan2(h + z, w - y))


def image_segment(rotation: np.ndarray, start: np.ndarray, end: np.ndarray,
                  camera: np.ndarray) -> np.ndarray:
    """Normalised image segment of the 3-D corridor-frame segment start-end."""
    pts = []
    for p in (start, end):
        ray = rotation @ (np.asarray(p, float) - camera)
        pts.extend(ray[:2] / ray[2])
    return np.array(pts)


def corridor_scene(y: float, z: float, rotation: np.ndarray, inner: bool = True):
    """Segments along the corridor (corners and, with `inner`, door tops and floor tiles),
    and the evidence: door edges on the walls, tile joints across the floor."""
    cam = np.array([0.0, y, z])
    ahead, lateral, vertical = [], [], []
    for ye in (-W, W):
        for ze in (-H, H):
            ahead.append(image_segment(rotation, [1.6, ye, ze], [25.0, ye, ze], cam))
    if inner:
        for x0 in np.arange(1.5, 12.0, 2.5):
            for ye in (-W, W):                                # door tops at z = 0.85 m
                ahead.append(image_segment(rotation, [x0, ye, 0.85], [x0 + 0.9, ye, 0.85], cam))
                vertical.append(image_segment(rotation, [x0, ye, -H], [x0, ye, 0.85], cam))
        for ye in (-0.5, 0.5):                                # floor tile lines
            ahead.append(image_segment(rotation, [2.0, ye, -H], [25.0, ye, -H], cam))
        for x0 in np.arange(2.0, 12.0, 0.5):                  # tile joints across the floor
            lateral.append(image_segment(rotation, [x0, -W, -H], [x0, W, -H], cam))
    return np.array(ahead), np.array(lateral).reshape(-1, 4), np.array(vertical).reshape(-1, 4)


@pytest.mark.parametrize(("y", "z", "w", "h"), [(0, 0, 1, 1.25), (0.3, -0.2, 1, 1.25),
                                                (-0.7, 0.6, 1, 1.25), (0.9, -0.9, 1.5, 1.2),
                                                (0.01, 0.5, 0.8, 2.0)])
def test_offsets_are_exact_for_a_pinhole_in_a_rectangular_corridor(y: float, z: float, w: float,
                                                                   h: float) -> None:
    angles = edge_angles(y, z, w, h)
    off = offsets(angles)
    assert off.lateral == pytest.approx(y / w, abs=1e-12)
    assert off.vertical == pytest.approx(z / h, abs=1e-12)
    assert off.residual == pytest.approx(0.0, abs=1e-12)
    for missing in range(4):                 # any three edges determine both offsets
        three = tuple(math.nan if q == missing else a for q, a in enumerate(angles))
        off3 = offsets(three)
        assert off3.residual is None
        assert (off3.lateral, off3.vertical) == pytest.approx((y / w, z / h), abs=1e-12)


def test_offsets_need_a_pair_for_each_axis_and_flag_an_inconsistent_edge() -> None:
    angles = edge_angles(0.2, -0.1)
    assert offsets((angles[0], angles[1], math.nan, math.nan)) is None   # right wall only
    assert offsets((math.nan,) * 4) is None
    wrong = (angles[0] + 0.1, *angles[1:])
    assert abs(offsets(wrong).residual) > 0.1


def test_derotate_and_reproject_are_inverse_and_the_vp_goes_to_the_origin() -> None:
    rotation = rotation_from_attitude(*np.radians([8, -12, 20]))
    rng = np.random.default_rng(0)
    pts = rng.uniform(-0.5, 0.5, (40, 2))
    back, valid = derotate(pts, rotation)
    assert valid.all()
    assert np.allclose(reproject(back, rotation), pts)
    ahead = rotation[:, 0]
    origin, _ = derotate(np.array([ahead[:2] / ahead[2]]), rotation)
    assert np.allclose(origin, 0.0, atol=1e-12)


@pytest.mark.parametrize(("y", "z", "attitude_deg"), [(0.0, 0.0, (0, 0, 0)),
                                                      (0.35, -0.4, (5, -8, 12)),
                                                      (-0.6, 0.5, (-10, 6, -20))])
def test_corners_are_chosen_among_door_tops_and_tile_lines(y: float, z: float,
                                                           attitude_deg: tuple) -> None:
    rotation = rotation_from_attitude(*np.radians(attitude_deg))
    ahead, lateral, vertical = corridor_scene(y, z, rotation)
    fit = fit_quadrants(ahead, rotation, PrincipalLineParams(), lateral, vertical)
    assert fit.angle_rad == pytest.approx(edge_angles(y, z), abs=1e-3)
    off = offsets(fit.angle_rad)
    assert (off.lateral, off.vertical) == pytest.approx((y / W, z / H), abs=2e-3)
    assert all(n >= 1 for n in fit.n_segments)


def test_an_edge_inconsistent_with_the_other_three_is_replaced() -> None:
    rotation = rotation_from_attitude(0.0, 0.0, 0.0)
    y, z = 0.2, -0.3
    ahead, _, _ = corridor_scene(y, z, rotation, inner=False)
    cam = np.array([0.0, y, z])
    # a strong line on the right wall only, 0.4 m below the ceiling: the strongest mode of
    # the right-ceiling quadrant, but it breaks the four-edge consistency
    strong = [image_segment(rotation, [x0, -W, H - 0.4], [x0 * 1.6, -W, H - 0.4], cam)
              for x0 in (1.5, 2.5, 4.0, 6.5)]
    fit = fit_quadrants(np.vstack((ahead, strong)), rotation, PrincipalLineParams())
    assert fit.angle_rad[Quadrant.RIGHT_CEILING] == pytest.approx(edge_angles(y, z)[0],
                                                                  abs=1e-3)


def test_empty_or_one_sided_input_gives_missing_quadrants() -> None:
    rotation = rotation_from_attitude(0.0, 0.0, 0.0)
    empty = fit_quadrants(np.zeros((0, 4)), rotation, PrincipalLineParams())
    assert all(math.isnan(a) for a in empty.angle_rad)
    ahead, _, _ = corridor_scene(0.1, 0.1, rotation, inner=False)
    right = fit_quadrants(ahead[:2], rotation, PrincipalLineParams())   # right wall corners
    assert math.isfinite(right.angle_rad[Quadrant.RIGHT_CEILING])
    assert math.isnan(right.angle_rad[Quadrant.LEFT_FLOOR])


def test_evidence_refutes_an_inner_box_of_floor_tile_lines() -> None:
    # the floor corners seen only in short pieces, the tile lines at +-0.5 m continuous: the
    # tile lines form a consistent "inner box" with the ceiling corners, and only the tile
    # joints across the floor (which reach the walls) show they are on the floor
    rotation = rotation_from_attitude(*np.radians([3, 5, -6]))
    y, z = 0.15, -0.25
    cam = np.array([0.0, y, z])
    ahead, lateral, vertical = corridor_scene(y, z, rotation)
    floor_corner = [0, 2]                      # corridor_scene's (ye, -H) corners
    pieces = [image_segment(rotation, [x0, ye, -H], [x0 + 0.5, ye, -H], cam)
              for ye in (-W, W) for x0 in (1.6, 2.6)]
    ahead = np.vstack((np.delete(ahead, floor_corner, axis=0), pieces))
    truth = edge_angles(y, z)
    blind = fit_quadrants(ahead, rotation, PrincipalLineParams())
    seeing = fit_quadrants(ahead, rotation, PrincipalLineParams(), lateral, vertical)
    floor = (Quadrant.RIGHT_FLOOR, Quadrant.LEFT_FLOOR)
    assert all(abs(blind.angle_rad[q] - truth[q]) > 0.1 for q in floor)
    assert all(seeing.angle_rad[q] == pytest.approx(truth[q], abs=1e-3) for q in floor)
