"""No input makes the pipeline raise from inside: random drawings, cameras and segments."""

from __future__ import annotations

import math

import cv2
import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from uav_corridor.common.camera_model import CameraModel
from uav_corridor.vision import CorridorEstimator, SegmentClass, SegmentSet

FUZZ = settings(max_examples=120, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

drawing = st.fixed_dictionaries({
    "width": st.integers(32, 160), "height": st.integers(32, 120),
    "fill": st.integers(0, 255), "noise": st.sampled_from([0.0, 3.0, 40.0]),
    "lines": st.lists(st.tuples(st.floats(-0.2, 1.2), st.floats(-0.2, 1.2),
                                st.floats(-0.2, 1.2), st.floats(-0.2, 1.2),
                                st.integers(0, 255), st.integers(1, 4)), max_size=40),
    "hfov_deg": st.floats(30.0, 130.0), "shift": st.floats(-0.3, 0.3),
    "colour": st.booleans(), "seed": st.integers(0, 1000),
})


def _make(d: dict) -> tuple[np.ndarray, CameraModel]:
    w, h = d["width"], d["height"]
    img = np.full((h, w), d["fill"], np.uint8)
    for x1, y1, x2, y2, value, thick in d["lines"]:
        cv2.line(img, (round(x1 * w), round(y1 * h)), (round(x2 * w), round(y2 * h)), value,
                 thick)
    if d["noise"]:
        rng = np.random.default_rng(d["seed"])
        img = np.clip(img + rng.normal(0, d["noise"], img.shape), 0, 255).astype(np.uint8)
    if d["colour"]:
        img = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
    f = 0.5 * w / math.tan(math.radians(d["hfov_deg"]) / 2)
    cam = CameraModel(f, f, (w - 1) / 2 + d["shift"] * w, (h - 1) / 2, w, h)
    return img, cam


@FUZZ
@given(drawing)
def test_any_drawing_gives_a_result(d: dict) -> None:
    image, camera = _make(d)
    result = CorridorEstimator(camera).estimate(image)
    assert isinstance(result.ok, bool)
    assert result.ok == (result.reason is None) == (result.failure == "")
    if result.rotation is not None:
        assert np.allclose(result.rotation.T @ result.rotation, np.eye(3), atol=1e-9)
    if result.ok:
        assert abs(result.lateral) < 1 and abs(result.vertical) < 1
        assert all(math.isfinite(v) for v in result.vanishing_point)


@FUZZ
@given(st.integers(0, 60), st.integers(0, 2**31 - 1), st.floats(1e-3, 1e5),
       st.booleans())
def test_any_finite_segments_give_a_pose_result(n: int, seed: int, scale: float,
                                                degenerate: bool) -> None:
    rng = np.random.default_rng(seed)
    segments = rng.normal(160.0, scale, (n, 4))
    if degenerate and n:
        segments[: n // 2, 2:] = segments[: n // 2, :2]         # zero-length segments
    labels = rng.integers(0, 3, n).astype(np.int8)
    support = rng.integers(-1, 3, n).astype(np.int8)
    rotation = Rotation.random(random_state=seed).as_matrix()
    camera = CameraModel(200.0, 200.0, 159.5, 119.5, 320, 240)
    result = CorridorEstimator(camera).estimate_pose(SegmentSet(segments, labels, support),
                                                     (160.0, 120.0), rotation)
    assert result.ok == (result.reason is None)
    assert result.support.shape == (n,)
    assert set(np.unique(labels)) <= {c.value for c in SegmentClass}
