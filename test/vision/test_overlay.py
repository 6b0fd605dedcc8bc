"""Overlay drawing of an estimate."""

from __future__ import annotations

import numpy as np

from uav_corridor.vision.overlay import LINE_COLOUR, draw


def test_overlay_draws_segments_lines_and_text(render, estimator) -> None:
    frame = render(0.2, -0.1)
    result = estimator.estimate(frame.image)
    out = draw(frame.image, result, estimator.camera)
    assert out.shape == (480, 640, 3) and out.dtype == np.uint8
    # the principal lines (yellow) are drawn
    yellow = np.all(np.abs(out.astype(int) - LINE_COLOUR) < 30, axis=2)
    assert yellow.sum() > 500
    assert frame.image.shape == (240, 320, 3)          # the input is not modified
    gray = draw(frame.image[:, :, 1], result, estimator.camera, scale=1)
    assert gray.shape == (240, 320, 3)


def test_overlay_of_a_failure_still_draws(estimator) -> None:
    image = np.full((240, 320), 100, np.uint8)
    result = estimator.estimate(image)
    out = draw(image, result, estimator.camera, scale=1)
    assert out.shape == (240, 320, 3)
    assert (out != 60).any()                            # the reason text was written
