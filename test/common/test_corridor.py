"""Corridor geometry: frames and normalised offsets."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uav_corridor.common.corridor import CorridorGeometry


def test_frames_round_trip_and_offsets() -> None:
    corridor = CorridorGeometry(origin_m=(4.0, 1.0, 1.25), yaw_rad=math.pi / 2, length_m=10.0,
                                width_m=2.0, height_m=2.5)
    p_world = np.array([3.5, 3.0, 1.875])  # 2 m along, 0.5 m left (world -x), 0.625 m up
    p_corr = corridor.to_corridor(p_world)
    np.testing.assert_allclose(p_corr, [2.0, 0.5, 0.625], atol=1e-12)
    np.testing.assert_allclose(corridor.to_world(p_corr), p_world, atol=1e-12)
    assert corridor.normalised_offsets(p_world) == pytest.approx((0.5, 0.5))
    assert corridor.inside(p_world) and not corridor.inside(p_world, margin_m=0.6)


@pytest.mark.parametrize("kwargs, match", [
    (dict(width_m=0.0), "width_m must be positive"),
    (dict(origin_m=(0.0, 0.0, 0.5)), "below the world"),
    (dict(yaw_rad=math.nan), "finite"),
])
def test_invalid_geometry(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        CorridorGeometry(**kwargs)
