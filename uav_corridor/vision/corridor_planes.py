"""Where a camera ray meets the corridor: back-projection onto its four planes.

Corridor frame k: x ahead, y left, z up, origin on the centre line at mid-height; the walls
are the planes y = +-W/2, the ceiling z = +H/2, the floor z = -H/2 (W, H the corridor's
width and height). Camera optical frame: x right, y down, z forward; R_c_from_k maps
corridor vectors into it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: plane indices of `back_project`
LEFT_WALL, RIGHT_WALL, CEILING, FLOOR = 0, 1, 2, 3
PLANE_NAMES = ("left wall", "right wall", "ceiling", "floor")


@dataclass(frozen=True)
class BackProjection:
    """Per ray: the point it meets (corridor frame, the camera at x = 0), its distance X
    along the corridor from the camera, the plane, the plane's perpendicular distance from
    the camera, and whether it is usable."""

    points_m: np.ndarray  # (N, 3)
    along_m: np.ndarray  # (N,)
    plane: np.ndarray  # (N,) int
    distance_m: np.ndarray  # (N,)
    valid: np.ndarray  # (N,) bool


def back_project(rays_c: np.ndarray, rotation_c_from_k: np.ndarray, y_m: float, z_m: float,
                 half_width_m: float, half_height_m: float, plane_margin: float = 0.0
                 ) -> BackProjection:
    """Rays (N, 3) in the camera optical frame from the camera at (0, y, z) -> where they
    meet the corridor.

    A ray d (corridor frame, d = R^T r) meets the left wall y = +W/2 at s = (W/2 - y)/d_y
    (d_y > 0), the right wall at (-W/2 - y)/d_y (d_y < 0), the ceiling at (H/2 - z)/d_z
    (d_z > 0), the floor at (-H/2 - z)/d_z (d_z < 0). Inside a box the first plane met is
    the visible surface: the point is (0, y, z) + s d and X = s d_x. Rays pointing
    backwards, or whose two nearest planes are within `plane_margin` of each other in ray
    length (an edge), are not valid.
    """
    d = np.asarray(rays_c, float).reshape(-1, 3) @ np.asarray(rotation_c_from_k, float)
    n = len(d)
    dist = np.array([half_width_m - y_m, half_width_m + y_m, half_height_m - z_m,
                     half_height_m + z_m])
    comp = np.column_stack((d[:, 1], -d[:, 1], d[:, 2], -d[:, 2]))
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(comp > 1e-12, dist / np.where(comp > 1e-12, comp, 1.0), np.inf)
    if n == 0:
        empty = np.zeros(0)
        return BackProjection(np.zeros((0, 3)), empty, np.zeros(0, int), empty,
                              np.zeros(0, bool))
    order = np.argsort(s, axis=1)
    rows = np.arange(n)
    plane = order[:, 0]
    first = s[rows, plane]
    second = s[rows, order[:, 1]]
    valid = np.isfinite(first) & (d[:, 0] > 0) & bool(np.all(dist > 0)) & \
        (second > first * (1.0 + plane_margin))
    scale = np.where(valid, first, np.nan)
    points = np.array([0.0, y_m, z_m]) + scale[:, None] * d
    return BackProjection(points, points[:, 0], plane, dist[plane], valid)


def depth_std_m(along_m: np.ndarray, distance_m: np.ndarray, angle_std_rad: float
                ) -> np.ndarray:
    """1-sigma error of X for an angular error of the ray: X = h cot(theta) gives
    |dX/dtheta| = (X^2 + h^2) / h."""
    return (np.square(along_m) + np.square(distance_m)) / distance_m * angle_std_rad
