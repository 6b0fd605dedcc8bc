"""Rectification, resize and colour conversion of camera frames, with the published model."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from uav_corridor.camera.processing import (
    FrameFormatError,
    ImageProcessor,
    ProcessingOptions,
)
from uav_corridor.common.camera_model import CameraModel

CAMERA = CameraModel(200.0, 200.0, 159.5, 119.5, 320, 240)
DISTORTED = CameraModel(200.0, 200.0, 159.5, 119.5, 320, 240, (-0.3, 0.08, 0.0, 0.0, 0.0))
FISHEYE = CameraModel(200.0, 200.0, 159.5, 119.5, 320, 240, (0.05, -0.01, 0.0, 0.0),
                      "equidistant")


@pytest.mark.parametrize(("frame_shape", "encoding", "out_shape"), [
    ((240, 320, 3), "bgr8", (240, 320, 3)),
    ((240, 320, 3), "mono8", (240, 320)),
    ((240, 320), "bgr8", (240, 320, 3)),
    ((240, 320, 1), "mono8", (240, 320)),
    ((240, 320, 4), "bgr8", (240, 320, 3)),
    ((240, 320, 4), "mono8", (240, 320)),
])
def test_encoding_conversion(frame_shape: tuple[int, ...], encoding: str,
                             out_shape: tuple[int, ...]) -> None:
    frame = np.full(frame_shape, 77, np.uint8)
    image, camera = ImageProcessor(CAMERA, ProcessingOptions(encoding=encoding)).apply(frame)
    assert image.shape == out_shape
    assert image.dtype == np.uint8
    assert int(image.mean()) == 77
    assert camera == CAMERA


def test_mono8_uses_luma_weights() -> None:
    frame = np.zeros((10, 10, 3), np.uint8)
    frame[..., 2] = 255  # pure red in BGR
    image, _ = ImageProcessor(CAMERA, ProcessingOptions(encoding="mono8")).apply(frame)
    assert int(image[0, 0]) == 76  # 0.299 * 255


def test_resize_scales_the_camera_model() -> None:
    processor = ImageProcessor(CAMERA, ProcessingOptions(width=160, height=120))
    image, camera = processor.apply(np.zeros((240, 320, 3), np.uint8))
    assert image.shape == (120, 160, 3)
    assert (camera.width, camera.height) == (160, 120)
    assert camera.fx == pytest.approx(100.0)
    assert camera.cx == pytest.approx(79.5)  # pixel centres: (159.5 + 0.5) / 2 - 0.5


def test_frames_of_another_size_get_the_model_scaled_to_them() -> None:
    processor = ImageProcessor(CAMERA)
    assert processor.scales_camera(640, 480)
    assert not processor.scales_camera(320, 240)
    image, camera = processor.apply(np.zeros((480, 640, 3), np.uint8))
    assert image.shape == (480, 640, 3)
    assert camera.fx == pytest.approx(400.0)
    assert camera.cy == pytest.approx(239.5)


@pytest.mark.parametrize("model", [DISTORTED, FISHEYE], ids=["plumb_bob", "equidistant"])
@pytest.mark.parametrize("out_size", [(320, 240), (160, 120)])
def test_rectification_moves_distorted_points_to_their_ideal_place(
        model: CameraModel, out_size: tuple[int, int]) -> None:
    ideal_points = np.array([[40.0, 30.0], [280.0, 200.0], [60.0, 210.0], [159.5, 119.5]])
    # Where the lens puts each ideal point: project its ray with the distortion model.
    rays = np.column_stack(((ideal_points - [model.cx, model.cy]) / model.fx, np.ones(4)))
    dist = np.asarray(model.distortion)
    if model.distortion_model == "equidistant":
        distorted, _ = cv2.fisheye.projectPoints(rays.reshape(-1, 1, 3), np.zeros(3),
                                                 np.zeros(3), model.K, dist)
    else:
        distorted, _ = cv2.projectPoints(rays, np.zeros(3), np.zeros(3), model.K, dist)
    frame = np.zeros((240, 320, 3), np.uint8)
    for u, v in distorted.reshape(-1, 2):
        cv2.circle(frame, (round(u), round(v)), 3, (255, 255, 255), -1)
    options = ProcessingOptions(width=out_size[0], height=out_size[1], rectify=True)
    image, camera = ImageProcessor(model, options).apply(frame)
    assert not camera.has_distortion
    assert camera.distortion_model == "plumb_bob"
    scale = out_size[0] / 320
    grey = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    for u, v in ideal_points:
        u_out, v_out = (u + 0.5) * scale - 0.5, (v + 0.5) * scale - 0.5
        r = 6
        patch = grey[round(v_out) - r:round(v_out) + r + 1, round(u_out) - r:round(u_out) + r + 1]
        m = cv2.moments(patch.astype(np.float32))
        assert m["m00"] > 0, f"no blob near ({u_out:.1f}, {v_out:.1f})"
        centre = np.array([m["m10"], m["m01"]]) / m["m00"] + [round(u_out) - r, round(v_out) - r]
        assert np.linalg.norm(centre - [u_out, v_out]) < 1.0 + scale


def test_rectify_without_distortion_only_resizes() -> None:
    options = ProcessingOptions(width=160, height=120, rectify=True)
    image, camera = ImageProcessor(CAMERA, options).apply(np.full((240, 320, 3), 9, np.uint8))
    assert image.shape == (120, 160, 3)
    assert int(image.mean()) == 9
    assert not camera.has_distortion


@pytest.mark.parametrize(("frame", "match"), [
    (np.zeros((0, 10, 3), np.uint8), "non-empty"),
    (np.zeros((10, 10, 3), np.float32), "uint8"),
    (np.zeros((10, 10, 2), np.uint8), "channels"),
    (np.zeros(10, np.uint8), "non-empty uint8 image"),
])
def test_bad_frames_raise(frame: np.ndarray, match: str) -> None:
    with pytest.raises(FrameFormatError, match=match):
        ImageProcessor(CAMERA).apply(frame)


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"encoding": "rgb8"}, "encoding"), ({"width": 100}, "both width and height"),
    ({"width": -1, "height": -1}, "both width and height"),
])
def test_options_are_checked(kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        ProcessingOptions(**kwargs)
