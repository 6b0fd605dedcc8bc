"""Painting a `vision.clutter.Clutter` onto the synthetic corridor's faces.

`clutter_textures(scene, clutter)` paints the six faces (left wall, right wall, floor,
ceiling, end wall, entrance) as float BGR textures in the coordinates of
`synthetic._ray_cast` (walls: rows from the ceiling down, columns along x; floor and ceiling:
rows from the right wall y = -W across, columns along x). Hand-written: procedural textures
for the ray caster (no installed library draws these).
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from uav_corridor.vision.clutter import Clutter, Colour, random_colour
from uav_corridor.vision.decor import grain


def _rect(tex: np.ndarray, x0: int, y0: int, x1: int, y1: int, colour: Colour) -> None:
    cv2.rectangle(tex, (int(x0), int(y0)), (int(x1), int(y1)), colour, -1)


def clutter_textures(scene, clutter: Clutter) -> tuple[np.ndarray, ...]:
    """Float BGR textures of (left, right, floor, ceiling, end, entrance)."""
    rng = np.random.default_rng(clutter.seed + 7)
    return (_wall(scene, clutter, 1, rng), _wall(scene, clutter, -1, rng),
            _floor(scene, clutter, rng), _ceiling(scene, clutter, rng),
            _end(scene, clutter, rng), _end(scene, clutter, rng))


def _wall(scene, clutter: Clutter, side: int, rng: np.random.Generator) -> np.ndarray:
    ppm = scene.texture_px_per_m
    rows, cols = round(scene.height_m * ppm), round(scene.length_m * ppm)
    st = clutter.left if side > 0 else clutter.right
    tex = np.empty((rows, cols, 3), np.float32)
    tex[:] = st.colour
    tex += grain(rng, (rows, cols), 3.0)[:, :, None]
    floor = rows - 1

    def row(z_above_floor_m: float) -> int:
        return floor - round(z_above_floor_m * ppm)

    if st.wainscot_m:
        _rect(tex, 0, row(st.wainscot_m), cols - 1, floor, st.wainscot_colour)
        _rect(tex, 0, row(st.wainscot_m) - 2, cols - 1, row(st.wainscot_m), st.cornice_colour)
    if st.handrail_z_m:
        top = row(st.handrail_z_m)
        _rect(tex, 0, top, cols - 1, top + round(0.045 * ppm), st.handrail_colour)
        shadow = tex[top + round(0.045 * ppm): top + round(0.075 * ppm)]
        shadow *= 0.75
    if st.tray_z_m:
        top = round(st.tray_z_m * ppm)
        _rect(tex, 0, top, cols - 1, top + round(0.06 * ppm), (120.0, 122.0, 125.0))
    for side_, x, z, w, h, colour in clutter.posters:
        if side_ != side:
            continue
        x0, x1, y1, y0 = round(x * ppm), round((x + w) * ppm), row(z), row(z + h)
        _rect(tex, x0 - 3, y0 - 3, x1 + 3, y1 + 3, (40.0, 40.0, 40.0))
        _rect(tex, x0, y0, x1, y1, colour)
        ink = tuple(255.0 - c for c in colour)
        for line in range(y0 + 8, y1 - 6, int(rng.integers(6, 14))):
            length = int((x1 - x0 - 12) * rng.uniform(0.4, 1.0))
            _rect(tex, x0 + 6, line, x0 + 6 + length, line + 2, ink)
    if st.baseboard_m:
        _rect(tex, 0, row(st.baseboard_m), cols - 1, floor, st.baseboard_colour)
    if st.cornice_m:
        _rect(tex, 0, 0, cols - 1, round(st.cornice_m * ppm), st.cornice_colour)
    for door in clutter.doors:
        if door.side != side:
            continue
        left, right = round(door.x_m * ppm), round((door.x_m + door.width_m) * ppm)
        top, frame = row(door.height_m), round(0.05 * ppm)
        _rect(tex, left - frame, top - frame, right + frame, floor, door.frame_colour)
        if door.state == "closed":
            _rect(tex, left, top, right, floor, door.colour)
            hx, hy = right - round(0.12 * ppm), row(1.0)
            _rect(tex, hx - round(0.08 * ppm), hy, hx, hy + round(0.03 * ppm),
                  (30.0, 30.0, 30.0))
            if door.window:
                _rect(tex, left + round(0.2 * ppm), top + round(0.2 * ppm),
                      right - round(0.2 * ppm), row(1.3), (70.0, 60.0, 50.0))
        else:                                  # a dark room behind the opening
            dark = float(rng.uniform(15.0, 70.0))
            tex[top:floor + 1, max(0, left):right] = dark
            room_floor = row(float(rng.uniform(0.0, 0.05)))
            tex[room_floor:floor + 1, max(0, left):right] = dark * 1.6
    return tex


def _floor(scene, clutter: Clutter, rng: np.random.Generator) -> np.ndarray:
    ppm = scene.texture_px_per_m
    rows, cols = round(scene.width_m * ppm), round(scene.length_m * ppm)
    step = max(2, round(clutter.tile_m * ppm))
    base = np.array(clutter.floor_colour, np.float32)
    if clutter.floor_style == "plain":
        tex = np.empty((rows, cols, 3), np.float32)
        tex[:] = base
        tex += grain(rng, (rows, cols), 4.0)[:, :, None]
    else:
        n_r, n_c = rows // step + 2, cols // step + 2
        spread = 8.0 if clutter.floor_style == "tiles" else 0.0
        shades = rng.normal(0.0, spread, (n_r, n_c))
        if clutter.floor_style == "checker":
            shades += 40.0 * ((np.add.outer(np.arange(n_r), np.arange(n_c)) % 2) - 0.5)
        tiles = np.repeat(np.repeat(shades, step, 0), step, 1)[:rows, :cols]
        tex = (base[None, None, :] + tiles[:, :, None]).astype(np.float32)
        grout = max(1, round(0.008 * ppm))
        offset = int(rng.integers(0, step))
        for r in range((rows // 2) % step, rows, step):
            tex[r:r + grout] = clutter.grout_colour
        for c in range(offset, cols, step):
            tex[:, c:c + grout] = clutter.grout_colour
    if clutter.border_m:
        b = round(clutter.border_m * ppm)
        tex[:b] = clutter.border_colour
        tex[rows - b:] = clutter.border_colour
    # soft shadows (objects, lights): darker blobs; and darkening into the corners
    mask = np.zeros((rows // 4 + 1, cols // 4 + 1), np.float32)
    for x, y, length, width, angle in clutter.shadows:
        centre = ((x * ppm) / 4, ((y + scene.width_m / 2) * ppm) / 4)
        box = cv2.boxPoints((centre, (length * ppm / 4, width * ppm / 4),
                             math.degrees(angle)))
        cv2.fillConvexPoly(mask, box.astype(np.int32), 0.35)
    if mask.any():
        mask = cv2.GaussianBlur(mask, (0, 0), 3.0)
        tex *= (1.0 - cv2.resize(mask, (cols, rows)))[:, :, None]
    _corner_darkening(tex, clutter.corner_shadow, ppm, axis=0)
    return tex


def _corner_darkening(tex: np.ndarray, amount: float, ppm: float, axis: int) -> None:
    """Darken the texture towards both of its edges along `axis` (ambient occlusion)."""
    if amount <= 0:
        return
    n = tex.shape[axis]
    d = np.minimum(np.arange(n), np.arange(n)[::-1]) / (0.12 * ppm)
    profile = (1.0 - amount * np.exp(-d)).astype(np.float32)
    tex *= profile[:, None, None] if axis == 0 else profile[None, :, None]


def _ceiling(scene, clutter: Clutter, rng: np.random.Generator) -> np.ndarray:
    ppm = scene.texture_px_per_m
    rows, cols = round(scene.width_m * ppm), round(scene.length_m * ppm)
    tex = np.empty((rows, cols, 3), np.float32)
    tex[:] = clutter.ceiling_colour
    tex += grain(rng, (rows, cols), 2.0)[:, :, None]
    joint = tuple(c * 0.88 for c in clutter.ceiling_colour)
    if clutter.ceiling_panels_m:
        step = round(clutter.ceiling_panels_m * ppm)
        for r in range(step // 2, rows, step):
            tex[r:r + 1] = joint
        for c in range(0, cols, step):
            tex[:, c:c + 1] = joint
    light_w = max(2, round(clutter.light_width_m * ppm))
    centres = [rows // 2] if clutter.light_rows == 1 else [rows // 3, 2 * rows // 3]
    for centre in centres:
        top, bottom = centre - light_w // 2, centre + light_w // 2
        if clutter.lights == "strip":
            _rect(tex, 0, top - 3, cols - 1, bottom + 3, (175.0, 175.0, 180.0))
            _rect(tex, 0, top, cols - 1, bottom, (255.0, 255.0, 255.0))
        elif clutter.lights == "lamps":
            x, length = round(float(rng.uniform(0.5, 2.0)) * ppm), round(1.2 * ppm)
            while x + length < cols:
                _rect(tex, x - 3, top - 3, x + length + 3, bottom + 3, (175.0, 175.0, 180.0))
                _rect(tex, x, top, x + length, bottom, (255.0, 255.0, 255.0))
                x += round(float(rng.uniform(2.0, 4.0)) * ppm)
    _corner_darkening(tex, 0.6 * clutter.corner_shadow, ppm, axis=0)
    return tex


def _end(scene, clutter: Clutter, rng: np.random.Generator) -> np.ndarray:
    ppm = scene.texture_px_per_m
    rows, cols = round(scene.height_m * ppm), round(scene.width_m * ppm)
    tex = np.empty((rows, cols, 3), np.float32)
    tex[:] = random_colour(rng, 110.0, 220.0)
    tex += grain(rng, (rows, cols), 3.0)[:, :, None]
    door_w = round(1.2 * ppm)
    left = (cols - door_w) // 2
    _rect(tex, left, rows - round(min(2.1, scene.height_m - 0.1) * ppm), left + door_w,
          rows - 1, random_colour(rng, 40.0, 160.0))
    return tex
