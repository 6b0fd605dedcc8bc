"""Cluttered corridors (vision.clutter, issue 14): the scenes, their rendering, and the
offsets' accuracy on them."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uav_corridor.common.camera_model import CameraModel
from uav_corridor.vision import CorridorEstimator
from uav_corridor.vision.clutter import Door, random_clutter
from uav_corridor.vision.synthetic import CorridorScene, render_corridor
from uav_corridor.vision.validation import (
    CLUTTER_HALF_HEIGHT_M,
    CLUTTER_HALF_WIDTH_M,
    cluttered_cases,
    cluttered_scene,
    score_case,
    summarise,
)

from .conftest import cluttered

SMALL = CameraModel(80.0, 80.0, 63.5, 47.5, 128, 96)
#: the fixed-seed set of the accuracy test (not a seed the parameters were tuned on)
ACCURACY_SEED = 5


def test_cases_and_scenes_are_seeded_and_in_the_issue_envelope() -> None:
    cases = cluttered_cases(60, seed=3)
    assert cases == cluttered_cases(60, seed=3) and cases != cluttered_cases(60, seed=4)
    assert {c.clutter_seed for c in cases}.isdisjoint(c.clutter_seed
                                                      for c in cluttered_cases(60, seed=4))
    assert max(abs(c.y_r) for c in cases) <= 0.8 and max(abs(c.z_r) for c in cases) <= 0.8
    assert max(abs(math.degrees(c.yaw_rad)) for c in cases) <= 15
    assert max(abs(math.degrees(c.roll_rad)) for c in cases) <= 10
    scenes = [cluttered_scene(c.clutter_seed)[0] for c in cases[:20]]
    for scene in scenes:
        assert CLUTTER_HALF_WIDTH_M[0] <= scene.width_m / 2 <= CLUTTER_HALF_WIDTH_M[1]
        assert CLUTTER_HALF_HEIGHT_M[0] <= scene.height_m / 2 <= CLUTTER_HALF_HEIGHT_M[1]
        assert all(d.height_m < scene.height_m for d in scene.clutter.doors)
    doors = [d for s in scenes for d in s.clutter.doors]
    assert {d.state for d in doors} == {"closed", "open", "leaf"}
    assert {d.side for d in doors} == {-1, 1}
    assert any(s.clutter.left.baseboard_m for s in scenes)
    assert any(s.clutter.left.handrail_z_m or s.clutter.right.handrail_z_m for s in scenes)
    assert {s.clutter.lights for s in scenes} >= {"strip", "lamps"}


def test_a_door_leaf_in_the_corridor_is_drawn_in_3d() -> None:
    rng = np.random.default_rng(0)
    clutter = random_clutter(rng, 2.0, 2.5, 20.0, 0.5, seed=0)
    leaf = Door(1, 3.0, 0.9, 2.0, (0.0, 0.0, 255.0), (20.0, 20.0, 20.0), "leaf",
                leaf_angle_rad=math.pi / 2)
    with_leaf = CorridorScene(width_m=2.0, height_m=2.5, length_m=20.0, seed=0,
                              clutter=type(clutter)(**{**vars(clutter), "doors": (leaf,)}))
    image = render_corridor(SMALL, x_m=0.5, scene=with_leaf).image.astype(int)
    red = (image[:, :, 2] > 120) & (image[:, :, 0] < 40) & (image[:, :, 1] < 40)
    assert red.sum() > 50                       # the leaf stands in the corridor ahead
    panel = with_leaf.clutter.panels[0]
    assert (panel.dx, panel.dy) == pytest.approx((0.0, -1.0), abs=1e-9)   # 90 deg open


def test_offsets_on_100_cluttered_frames(camera: CameraModel) -> None:
    """Issue 14's fixed-seed check: median offset errors <= 0.02 and wrong answers (ok with
    an error above 0.2) <= 2 % on 100 cluttered 320x240 frames; and most frames answered
    (ok rate measured 0.7-0.8 on such sets, docs/vision.md)."""
    estimator = CorridorEstimator(camera)
    results = [score_case(estimator, case, frame, frame.image)
               for case, frame in cluttered(100, ACCURACY_SEED)]
    s = summarise(results)
    assert s.n == 100 and (camera.width, camera.height) == (320, 240)
    assert s.median_abs_y <= 0.02 and s.median_abs_z <= 0.02
    assert s.wrong_rate <= 0.02
    assert s.ok_rate >= 0.7
    assert all(r.reason is not None for r in results if not r.ok)
