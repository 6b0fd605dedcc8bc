"""A camera whose picture stopped changing behind a live encoder (finding R8).

A hung capture pipeline often keeps its encoder running: frames keep arriving on time, each
the same picture. The vision would then report the same offsets forever, fresh by their
stamps. `FrozenFrameDetector` watches each frame's content:

- a frame *unchanged* from the previous one is byte-identical to it (a real sensor's noise
  makes two identical exposures practically impossible), or differs by less than
  `max_mean_change` grey levels on average (on a 32x24 thumbnail, so that JPEG re-encoding
  of the same picture counts as the same) while the vehicle moves faster than
  `min_speed_m_s` (a still camera may see a still scene);
- the camera is *frozen* once at least `max_unchanged_frames` consecutive frames were
  unchanged, over at least `min_unchanged_s` of their stamps. Both thresholds must hold, so
  a short burst of repeats at a high frame rate, or one slow repeat, is not frozen.

The first changed frame ends the streak at once.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass

import cv2
import numpy as np

from uav_corridor.util.config import param

#: thumbnail size (w, h) the content change is measured on
THUMBNAIL_PX = (32, 24)


@dataclass(frozen=True)
class FrozenParams:
    max_unchanged_frames: int = param(10, "consecutive unchanged frames after which the "
                                          "camera is frozen", min=2, max=100000)
    min_unchanged_s: float = param(0.5, "and over at least this much of their stamps",
                                   min=0.0, max=3600.0, unit="s")
    max_mean_change: float = param(0.5, "mean thumbnail change below which a frame is "
                                        "unchanged while the vehicle moves", min=0.0,
                                   max=255.0, unit="grey levels")
    min_speed_m_s: float = param(0.05, "speed above which the picture must change",
                                 min=0.0, max=100.0, unit="m/s")


@dataclass(frozen=True)
class FrozenState:
    frozen: bool
    unchanged_frames: int   # length of the current streak of unchanged frames
    unchanged_s: float      # stamp span of that streak
    mean_change: float      # thumbnail change from the previous frame (nan for the first)


class FrozenFrameDetector:
    """Feed every frame with its stamp (and the vehicle's speed when known)."""

    def __init__(self, params: FrozenParams | None = None) -> None:
        self.params = FrozenParams() if params is None else params
        self._digest: int | None = None
        self._thumb: np.ndarray | None = None
        self._streak_frames = 0
        self._streak_start_s = 0.0
        self._previous_s = 0.0

    def reset(self) -> None:
        self._digest, self._thumb, self._streak_frames = None, None, 0

    def update(self, image: np.ndarray, stamp_s: float,
               speed_m_s: float | None = None) -> FrozenState:
        data = np.ascontiguousarray(image)
        digest = zlib.crc32(data) ^ hash(data.shape)
        gray = data if data.ndim == 2 else cv2.cvtColor(data, cv2.COLOR_BGR2GRAY)
        thumb = cv2.resize(gray, THUMBNAIL_PX, interpolation=cv2.INTER_AREA).astype(np.float32)
        change = float("nan")
        if self._thumb is not None and self._thumb.shape == thumb.shape:
            change = float(np.mean(np.abs(thumb - self._thumb)))
        p = self.params
        moving = speed_m_s is not None and speed_m_s >= p.min_speed_m_s
        unchanged = self._digest is not None and (
            digest == self._digest or (moving and change < p.max_mean_change))
        if not unchanged:
            self._streak_frames, self._streak_start_s = 0, stamp_s
        else:
            if self._streak_frames == 0:
                self._streak_start_s = self._previous_s
            self._streak_frames += 1
        self._digest, self._thumb, self._previous_s = digest, thumb, stamp_s
        span = stamp_s - self._streak_start_s if self._streak_frames else 0.0
        frozen = self._streak_frames >= p.max_unchanged_frames and span >= p.min_unchanged_s
        return FrozenState(frozen, self._streak_frames, span, change)
