"""FrozenFrameDetector: identical or unchanging frames over frames and seconds (R8)."""

from __future__ import annotations

import numpy as np
import pytest

from uav_corridor.vision.frozen import FrozenFrameDetector, FrozenParams

RNG = np.random.default_rng(0)
#: a scene with structure at the thumbnail's scale: 8x6 blocks of random colour
SCENE = np.kron(RNG.integers(0, 255, (6, 8, 3), dtype=np.uint8),
                np.ones((40, 40, 1), np.uint8))


def noisy(image: np.ndarray, seed: int) -> np.ndarray:
    noise = np.random.default_rng(seed).integers(-2, 3, image.shape)
    return np.clip(image.astype(int) + noise, 0, 255).astype(np.uint8)


def feed(detector: FrozenFrameDetector, frames: list[np.ndarray], period_s: float,
         speed: float | None = None) -> list[bool]:
    return [detector.update(f, i * period_s, speed).frozen for i, f in enumerate(frames)]


def test_identical_frames_freeze_after_both_thresholds() -> None:
    det = FrozenFrameDetector(FrozenParams(max_unchanged_frames=10, min_unchanged_s=0.5))
    flags = feed(det, [SCENE] * 20, 1 / 30)   # 10 repeats take 0.33 s at 30 Hz
    assert flags.index(True) == 15            # 15 repeats = 0.5 s
    det = FrozenFrameDetector(FrozenParams(max_unchanged_frames=10, min_unchanged_s=0.5))
    flags = feed(det, [SCENE] * 20, 0.2)      # 0.5 s after 3 repeats: the count decides
    assert flags.index(True) == 10


def test_a_live_noisy_camera_of_a_still_scene_is_not_frozen() -> None:
    det = FrozenFrameDetector()
    assert not any(feed(det, [noisy(SCENE, i) for i in range(60)], 1 / 30, speed=0.0))


def test_unchanging_content_while_moving_is_frozen_but_not_while_still() -> None:
    frames = [noisy(SCENE, i) for i in range(60)]  # re-encoded, not identical
    assert not any(feed(FrozenFrameDetector(), frames, 1 / 30, speed=0.0))
    assert any(feed(FrozenFrameDetector(), frames, 1 / 30, speed=0.4))
    assert not any(feed(FrozenFrameDetector(), frames, 1 / 30))  # speed unknown


def test_a_changed_frame_ends_the_streak() -> None:
    det = FrozenFrameDetector(FrozenParams(max_unchanged_frames=3, min_unchanged_s=0.0))
    assert feed(det, [SCENE] * 5, 0.1)[-1]
    state = det.update(np.roll(SCENE, 40, axis=1), 0.6)
    assert not state.frozen and state.unchanged_frames == 0
    assert state.mean_change > 10


@pytest.mark.parametrize("shape", [(240, 320), (240, 320, 3)])
def test_grey_and_colour_frames(shape: tuple[int, ...]) -> None:
    frame = np.zeros(shape, np.uint8)
    det = FrozenFrameDetector(FrozenParams(max_unchanged_frames=2, min_unchanged_s=0.0))
    assert [det.update(frame, t).frozen for t in (0.0, 0.1, 0.2)] == [False, False, True]
