"""EstimatorParams: a parameter tree a ROS node can declare field by field."""

from __future__ import annotations

import dataclasses
import typing

import pytest

from uav_corridor.util.config import check_ranges, defaults, flatten, is_config, param_meta
from uav_corridor.vision import EstimatorParams, RansacParams, SegmentParams


def _leaves(cls: type, prefix: str = "") -> list[tuple[str, dataclasses.Field, object]]:
    hints = typing.get_type_hints(cls)
    out = []
    for f in dataclasses.fields(cls):
        if is_config(hints[f.name]):
            out += _leaves(hints[f.name], f"{prefix}{f.name}.")
        else:
            out.append((prefix + f.name, f, hints[f.name]))
    return out


def test_every_parameter_is_described_typed_and_in_range() -> None:
    from uav_corridor.ros.parameters import parameter_type

    leaves = _leaves(EstimatorParams)
    assert len(leaves) > 30
    for name, field, hint in leaves:
        meta = param_meta(field)
        assert meta["description"], name
        parameter_type(hint)                       # raises for a type ROS cannot declare
        if name.endswith(("_rad", "_px", "_m")):
            assert meta["unit"], f"{name} has no unit"
    check_ranges(EstimatorParams())
    flat = flatten(defaults(EstimatorParams))
    assert set(flat) == {name for name, _, _ in leaves}
    assert flat["segments.detector"] == "edlines" and flat["corridor_width_m"] == 0.0


@pytest.mark.parametrize(("params", "match"), [
    (EstimatorParams(segments=SegmentParams(detector="hough")), "not one of"),
    (EstimatorParams(ransac=RansacParams(inlier_threshold_rad=0.0)), "below its minimum"),
    (EstimatorParams(corridor_width_m=-1.0), "below its minimum"),
])
def test_out_of_range_parameters_are_refused(params: EstimatorParams, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        check_ranges(params)


def test_params_are_frozen_and_hashable() -> None:
    p = EstimatorParams()
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.min_segments = 3
    assert hash(p) == hash(EstimatorParams())
