"""Reference segments with trapezoidal speed profiles."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uav_corridor.common.corridor import CorridorGeometry
from uav_corridor.control import reference as ref


@pytest.mark.parametrize(("length", "v", "a"), [(4.0, 0.5, 1.0), (0.1, 0.5, 1.0)])
def test_segment_profile_is_consistent(length: float, v: float, a: float) -> None:
    seg = ref.Segment((1, 2, 3), (1 + length, 2, 3), 10.0, v, a)
    ts = np.linspace(9.0, 10.0 + seg.duration_s + 1.0, 4001)
    samples = [seg.sample(t) for t in ts]
    pos = np.array([s[0][0] for s in samples])
    vel = np.array([s[1][0] for s in samples])
    assert pos[0] == 1.0 and pos[-1] == pytest.approx(1 + length)
    assert vel.max() <= v + 1e-9 and vel.min() >= 0.0
    # velocity is the derivative of position, acceleration bounded by a
    assert np.allclose(np.gradient(pos, ts), vel, atol=0.02)
    assert max(abs(s[2][0]) for s in samples) <= a
    assert seg.done(10.0 + seg.duration_s) and not seg.done(10.0)


def test_path_legs_follow_each_other() -> None:
    r = ref.path((0, 0, 1), [(1, 0, 1), (1, 1, 1)], 0.0, 0.0, 0.5, 1.0)
    end_first = r.segments[0].duration_s
    assert r.sample(end_first + 0.01).position_m[1] > 0.0
    assert r.waypoint_index == 1
    t_end = end_first + r.segments[1].duration_s
    assert not r.finished(t_end - 0.1) and r.finished(t_end)
    assert r.sample(t_end + 5).position_m == pytest.approx((1, 1, 1))


def test_corridor_centre_line() -> None:
    g = CorridorGeometry(origin_m=(4.0, 1.0, 1.25), yaw_rad=math.pi / 2, length_m=10.0)
    r = ref.corridor_centre_line(g, (5.0, 3.0, 1.0), 0.0, 0.4, 1.0, end_margin_m=1.0)
    start, end = r.segments[0].start, r.goal_m
    assert start == pytest.approx((4.0, 3.0, 1.25))  # abreast of the vehicle, centre line
    assert end == pytest.approx((4.0, 10.0, 1.25))
    assert r.yaw_rad == pytest.approx(math.pi / 2)


@pytest.mark.parametrize(("call", "match"), [
    (lambda: ref.path((0, 0, 0), [], 0.0, 0.0, 1.0, 1.0), "at least one waypoint"),
    (lambda: ref.path((0, 0, 0), [(0, math.nan, 0)], 0.0, 0.0, 1.0, 1.0), "waypoint 0"),
    (lambda: ref.Segment((0, 0, 0), (1, 0, 0), 0.0, 0.0, 1.0), "must be positive"),
    (lambda: ref.hold((0, 0, 0), math.inf, 0.0), "yaw must be finite"),
])
def test_bad_references(call, match: str) -> None:
    with pytest.raises(ref.ReferenceError, match=match):
        call()
