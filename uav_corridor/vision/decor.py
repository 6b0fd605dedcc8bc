"""The standard decor of the synthetic corridor (the faces without `vision.clutter`): doors
with frames and handles, a dark baseboard and notice boards on the walls, floor tiles with
grout, ceiling panels and light boxes, an end wall with a door.

`standard_textures(scene, rng)` paints the six faces (left wall, right wall, floor, ceiling,
end wall, entrance) as float BGR textures in the coordinates of `synthetic._ray_cast` (walls:
rows from the ceiling down, columns along x; floor and ceiling: rows from the right wall
y = -W across, columns along x), `scene.texture_px_per_m` texture pixels per metre.
Hand-written: procedural textures for the ray caster (no installed library draws these).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import cv2
import numpy as np

if TYPE_CHECKING:
    from uav_corridor.vision.synthetic import CorridorScene


def standard_textures(scene: CorridorScene, rng: np.random.Generator
                      ) -> tuple[np.ndarray, ...]:
    """Float BGR textures of (left, right, floor, ceiling, end, entrance)."""
    return (_wall(scene, rng, (198, 208, 214)), _wall(scene, rng, (188, 200, 212)),
            _floor(scene, rng), _ceiling(scene, rng), _end_wall(scene, rng),
            _end_wall(scene, rng))


def grain(rng: np.random.Generator, shape: tuple[int, int], amplitude: float) -> np.ndarray:
    """Smooth random brightness variation (gray levels, about `amplitude` RMS) of a texture
    of `shape` (rows, columns): noise at 1/8 of the resolution, upsized."""
    small = rng.normal(0.0, amplitude, (max(2, shape[0] // 8), max(2, shape[1] // 8)))
    return cv2.resize(small, (shape[1], shape[0]), interpolation=cv2.INTER_CUBIC)


def _px(scene: CorridorScene, metres: float) -> int:
    return round(metres * scene.texture_px_per_m)


def _wall(scene: CorridorScene, rng: np.random.Generator,
          colour: tuple[int, int, int]) -> np.ndarray:
    """A wall texture: rows from ceiling (0) to floor, columns along the corridor."""
    rows, cols = _px(scene, scene.height_m), _px(scene, scene.length_m)
    tex = np.empty((rows, cols, 3), np.float32)
    tex[:] = colour
    tex += grain(rng, (rows, cols), 3.0)[:, :, None]
    floor_row = rows - 1
    base = _px(scene, scene.baseboard_height_m)
    cv2.rectangle(tex, (0, floor_row - base), (cols - 1, floor_row), (66, 68, 72), -1)
    x = rng.uniform(0.8, 2.5)
    while x + scene.door_width_m < scene.length_m - 0.5:
        if rng.random() < 0.75:
            _door(tex, scene, rng, x, floor_row)
        else:
            _board(tex, scene, rng, x)
        x += scene.door_width_m + rng.uniform(*scene.door_spacing_m)
    return tex


def _door(tex: np.ndarray, scene: CorridorScene, rng: np.random.Generator, x_m: float,
          floor_row: int) -> None:
    left, right = _px(scene, x_m), _px(scene, x_m + scene.door_width_m)
    top = floor_row - _px(scene, scene.door_height_m)
    frame = _px(scene, 0.05)
    wood = tuple(float(c) for c in rng.integers(40, 150, 3))
    cv2.rectangle(tex, (left - frame, top - frame), (right + frame, floor_row),
                  (70, 72, 78), -1)
    cv2.rectangle(tex, (left, top), (right, floor_row), wood, -1)
    hx = right - _px(scene, 0.12)
    hy = floor_row - _px(scene, 1.0)
    cv2.rectangle(tex, (hx - _px(scene, 0.06), hy), (hx, hy + _px(scene, 0.03)),
                  (30, 30, 30), -1)


def _board(tex: np.ndarray, scene: CorridorScene, rng: np.random.Generator,
           x_m: float) -> None:
    width = rng.uniform(0.5, 1.2)
    bottom = scene.height_m - rng.uniform(0.9, 1.2)
    top = bottom - rng.uniform(0.5, 0.8)
    colour = tuple(float(c) for c in rng.integers(60, 230, 3))
    cv2.rectangle(tex, (_px(scene, x_m), _px(scene, top)),
                  (_px(scene, x_m + width), _px(scene, bottom)), colour, -1)


def _floor(scene: CorridorScene, rng: np.random.Generator) -> np.ndarray:
    """Floor tiles: rows across the corridor (from y = -W), columns along it."""
    rows, cols = _px(scene, scene.width_m), _px(scene, scene.length_m)
    n_across = math.ceil(scene.width_m / scene.tile_m) + 1
    n_along = math.ceil(scene.length_m / scene.tile_m) + 1
    shades = 175 + rng.normal(0.0, 7.0, (n_across, n_along))
    tiles = cv2.resize(shades, None, fx=_px(scene, scene.tile_m), fy=_px(scene, scene.tile_m),
                       interpolation=cv2.INTER_NEAREST)[:rows, :cols]
    tex = np.repeat(tiles[:, :, None], 3, axis=2).astype(np.float32) * \
        np.array([0.95, 1.0, 1.04], np.float32)
    grout = max(1, _px(scene, 0.01))
    step = _px(scene, scene.tile_m)
    for r in range(0, rows, step):
        tex[r:r + grout] = 140
    for c in range(0, cols, step):
        tex[:, c:c + grout] = 140
    return tex


def _ceiling(scene: CorridorScene, rng: np.random.Generator) -> np.ndarray:
    rows, cols = _px(scene, scene.width_m), _px(scene, scene.length_m)
    tex = np.full((rows, cols, 3), 232.0, np.float32)
    tex += grain(rng, (rows, cols), 2.0)[:, :, None]
    step = _px(scene, scene.ceiling_panel_m)
    for r in range(step // 2, rows, step):
        tex[r:r + 1] = 212
    for c in range(0, cols, step):
        tex[:, c:c + 1] = 212
    half = rows // 2
    light_w, light_l = _px(scene, 0.3), _px(scene, 1.2)
    x = _px(scene, 1.5)
    while x + light_l < cols:
        cv2.rectangle(tex, (x - 3, half - light_w // 2 - 3), (x + light_l + 3,
                      half + light_w // 2 + 3), (180, 180, 185), -1)
        cv2.rectangle(tex, (x, half - light_w // 2), (x + light_l, half + light_w // 2),
                      (255, 255, 255), -1)
        x += _px(scene, scene.light_spacing_m)
    return tex


def _end_wall(scene: CorridorScene, rng: np.random.Generator) -> np.ndarray:
    rows, cols = _px(scene, scene.height_m), _px(scene, scene.width_m)
    tex = np.full((rows, cols, 3), (170.0, 185.0, 195.0), np.float32)
    tex += grain(rng, (rows, cols), 3.0)[:, :, None]
    door_w = _px(scene, 1.2)
    left = (cols - door_w) // 2
    cv2.rectangle(tex, (left, rows - _px(scene, 2.1)), (left + door_w, rows - 1),
                  (110, 120, 130), -1)
    return tex
