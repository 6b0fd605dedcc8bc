"""Finite-difference velocity: the baseline the estimators are compared with.

v_k = (p_k - p_(k-1)) / (t_k - t_(k-1)) (backward difference, world frame). Its noise is
sqrt(2) sigma / dt per axis: 0.14 m/s per axis (0.24 m/s 3D) for 1 mm noise at 100 Hz.
"""

from __future__ import annotations

import numpy as np


class FiniteDifference:
    """Streaming backward difference of positions (restarts when time does not advance)."""

    def __init__(self) -> None:
        self._last: tuple[float, np.ndarray] | None = None

    def add(self, stamp_s: float, position_m: np.ndarray) -> np.ndarray | None:
        """The velocity (3,) since the previous position, or None for the first one."""
        position = np.asarray(position_m, float)
        last, self._last = self._last, (stamp_s, position)
        if last is None or stamp_s <= last[0]:
            return None
        return (position - last[1]) / (stamp_s - last[0])


def finite_difference_velocity(t_s: np.ndarray, position_m: np.ndarray
                               ) -> tuple[np.ndarray, np.ndarray]:
    """Backward differences of a whole series: (t[1:], (p[k] - p[k-1]) / (t[k] - t[k-1]))."""
    t = np.asarray(t_s, float)
    p = np.asarray(position_m, float)
    return t[1:], np.diff(p, axis=0) / np.diff(t)[:, None]
