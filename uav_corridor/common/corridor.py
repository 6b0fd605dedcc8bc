"""The corridor's geometry and its frame.

Corridor frame: x along the corridor (forward, from the entrance), y to the left, z up, origin
on the centre line at mid-height at the entrance. It is placed in the world (REP-103 ENU) by
`origin_m` (the entrance centre point) and `yaw_rad` (the corridor's x axis heading).
Normalised offsets: y_r = y / (width/2), z_r = z / (height/2): 0 on the centre line, +1 at
the left wall / ceiling, -1 at the right wall / floor.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uav_corridor.util.config import param


@dataclass(frozen=True)
class CorridorGeometry:
    origin_m: tuple[float, float, float] = (4.0, 0.0, 1.25)
    yaw_rad: float = 0.0
    length_m: float = 12.0
    width_m: float = 2.0
    height_m: float = 2.5

    def __post_init__(self) -> None:
        if not all(math.isfinite(v) for v in (*self.origin_m, self.yaw_rad)):
            raise ValueError("corridor origin and yaw must be finite")
        for key in ("length_m", "width_m", "height_m"):
            if not getattr(self, key) > 0:
                raise ValueError(f"corridor {key} must be positive")
        if self.origin_m[2] < self.height_m / 2 - 1e-9:
            raise ValueError("corridor floor would be below the world's z = 0")

    @property
    def half_width_m(self) -> float:
        return self.width_m / 2

    @property
    def half_height_m(self) -> float:
        return self.height_m / 2

    def world_from_corridor(self) -> np.ndarray:
        """3x3 rotation taking corridor-frame vectors to the world frame."""
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    def to_corridor(self, p_world: np.ndarray) -> np.ndarray:
        """World point(s) (..., 3) -> corridor frame."""
        return (np.asarray(p_world, float) - self.origin_m) @ self.world_from_corridor()

    def to_world(self, p_corridor: np.ndarray) -> np.ndarray:
        return np.asarray(p_corridor, float) @ self.world_from_corridor().T + self.origin_m

    def normalised_offsets(self, p_world: np.ndarray) -> tuple[float, float]:
        """(y_r, z_r) of a world point."""
        p = self.to_corridor(p_world)
        return float(p[1] / self.half_width_m), float(p[2] / self.half_height_m)

    def inside(self, p_world: np.ndarray, margin_m: float = 0.0) -> bool:
        p = self.to_corridor(p_world)
        return bool(0.0 <= p[0] <= self.length_m
                    and abs(p[1]) <= self.half_width_m - margin_m
                    and abs(p[2]) <= self.half_height_m - margin_m)


_DEFAULT = CorridorGeometry()


@dataclass(frozen=True)
class CorridorParams:
    """The corridor as a parameter group (`corridor.*`), declared the same way by every node
    that needs it (sim_node, velocity_observer, position_controller), so that one shared
    parameter file (config/corridor.yaml) places it for all of them."""

    origin_m: tuple[float, ...] = param(_DEFAULT.origin_m, "corridor entrance centre (on the "
                                        "centre line, mid-height) in the world", unit="m")
    yaw_rad: float = param(_DEFAULT.yaw_rad, "heading of the corridor's x axis in the world",
                           min=-math.pi, max=math.pi, unit="rad")
    length_m: float = param(_DEFAULT.length_m, "corridor length", min=0.3, max=500.0,
                            unit="m")
    width_m: float = param(_DEFAULT.width_m, "corridor width", min=0.3, max=50.0, unit="m")
    height_m: float = param(_DEFAULT.height_m, "corridor height", min=0.3, max=50.0,
                            unit="m")

    def geometry(self) -> CorridorGeometry:
        """The geometry; ValueError when origin_m does not have 3 values or is invalid."""
        if len(self.origin_m) != 3:
            raise ValueError(f"corridor.origin_m needs 3 values, got {self.origin_m}")
        x, y, z = (float(v) for v in self.origin_m)
        return CorridorGeometry((x, y, z), self.yaw_rad, self.length_m, self.width_m,
                                self.height_m)
