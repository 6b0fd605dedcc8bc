"""Cluttered corridors for the synthetic renderer: what real corridors put on their faces.

`random_clutter(rng, width_m, height_m, length_m, camera_x_m)` draws a `Clutter`: wall, floor
and ceiling colours; doors of several widths and heights on both walls (closed, open onto a
dark room, or with the leaf swung into the corridor as a 3-D panel); baseboards and cornices
of contrasting colour; handrails with their shadow; a wainscot (lower wall of another colour);
posters and notice boards with text lines; cable trays; floor tiles with joints (plain,
checkerboard, or linoleum with a border stripe along the walls); ceiling panels, light strips
or lamp boxes; soft shadows on the floor, darkening into the corners, pools of light along
the corridor and vignetting. Almost all of these make straight lines through the corridor's
vanishing point that are *not* its corners (door tops, rails, board and tile edges, light
strips): the clutter the offsets must not be fooled by.

`clutter_textures(scene, clutter)` paints the six faces (left wall, right wall, floor,
ceiling, end wall, entrance) as float BGR textures in the coordinates of
`synthetic._ray_cast` (walls: rows from the ceiling down, columns along x; floor and ceiling:
rows from the right wall y = -W across, columns along x); `Panel`s are the 3-D door leaves the
ray caster intersects itself. Hand-written: procedural textures for the ray caster (no
installed library draws these).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import cv2
import numpy as np

from uav_corridor.vision.decor import grain

Colour = tuple[float, float, float]


@dataclass(frozen=True)
class Door:
    """A door on a wall (`side` +1 left, -1 right) from x_m to x_m + width_m."""

    side: int
    x_m: float
    width_m: float
    height_m: float
    colour: Colour
    frame_colour: Colour
    state: str = "closed"        # closed | open (a dark room behind) | leaf (3-D leaf out)
    window: bool = False
    leaf_angle_rad: float = 0.0  # a leaf's angle from the wall plane


@dataclass(frozen=True)
class Panel:
    """A vertical rectangle in the corridor (a door leaf): from the hinge (x, y) along the
    unit direction (dx, dy) for length_m, between heights z0 and z1 (corridor frame, m)."""

    x_m: float
    y_m: float
    dx: float
    dy: float
    length_m: float
    z0_m: float
    z1_m: float
    colour: Colour


@dataclass(frozen=True)
class WallStyle:
    colour: Colour
    baseboard_m: float           # 0: none
    baseboard_colour: Colour
    cornice_m: float             # 0: none
    cornice_colour: Colour
    handrail_z_m: float          # height above the floor of the rail's top, 0: none
    handrail_colour: Colour
    wainscot_m: float            # 0: none; else the lower wall up to this height
    wainscot_colour: Colour
    tray_z_m: float              # cable tray below the ceiling (distance from it), 0: none


@dataclass(frozen=True)
class Clutter:
    """Everything on the corridor's faces (see the module docstring)."""

    left: WallStyle
    right: WallStyle
    doors: tuple[Door, ...]
    posters: tuple[tuple[int, float, float, float, float, Colour], ...]  # side, x, z, w, h
    floor_colour: Colour
    floor_style: str             # tiles | checker | plain
    tile_m: float
    grout_colour: Colour
    border_m: float              # linoleum border stripe along the walls, 0: none
    border_colour: Colour
    ceiling_colour: Colour
    ceiling_panels_m: float      # 0: none
    lights: str                  # strip | lamps | none
    light_rows: int
    light_width_m: float
    face_shade: tuple[float, float, float, float, float, float]
    falloff_m: float             # brightness falls to 1/sqrt(2) at this distance
    light_pool: float            # amplitude of the brightness pools along x (0: none)
    light_period_m: float
    shadows: tuple[tuple[float, float, float, float, float], ...]  # floor x, y, len, w, angle
    corner_shadow: float         # darkening into the corners (0: none)
    vignette: float              # image corner darkening (0: none)
    half_width_m: float          # of the corridor it was drawn for (the leaves' hinges)
    seed: int

    @property
    def panels(self) -> tuple[Panel, ...]:
        """The door leaves swung into the corridor (heights above the floor)."""
        out = []
        for d in self.doors:
            if d.state == "leaf":
                a = d.leaf_angle_rad
                out.append(Panel(d.x_m + d.width_m, d.side * self.half_width_m, -math.cos(a),
                                 -d.side * math.sin(a), d.width_m * 0.96, 0.0,
                                 d.height_m * 0.99, d.colour))
        return tuple(out)


def _colour(rng: np.random.Generator, low: float, high: float, tint: float = 12.0) -> Colour:
    base = rng.uniform(low, high)
    return tuple(float(np.clip(base + rng.normal(0.0, tint), 0, 255)) for _ in range(3))


def _contrasting(rng: np.random.Generator, *others: Colour, min_diff: float = 45.0) -> Colour:
    for _ in range(50):
        c = _colour(rng, 20.0, 235.0, 20.0)
        if all(abs(np.mean(c) - np.mean(o)) >= min_diff for o in others):
            return c
    return (30.0, 30.0, 34.0) if np.mean(others[0]) > 128 else (225.0, 225.0, 220.0)


def _wall_style(rng: np.random.Generator, colour: Colour, floor: Colour,
                height_m: float) -> WallStyle:
    base = _contrasting(rng, colour, floor, min_diff=35.0)
    cornice = _contrasting(rng, colour, min_diff=30.0)
    rail = _contrasting(rng, colour, min_diff=40.0)
    wains = _contrasting(rng, colour, min_diff=25.0)
    return WallStyle(
        colour=colour,
        baseboard_m=float(rng.uniform(0.06, 0.18)) if rng.random() < 0.85 else 0.0,
        baseboard_colour=base,
        cornice_m=float(rng.uniform(0.04, 0.15)) if rng.random() < 0.45 else 0.0,
        cornice_colour=cornice,
        handrail_z_m=float(rng.uniform(0.8, 1.05)) if rng.random() < 0.35 else 0.0,
        handrail_colour=rail,
        wainscot_m=float(rng.uniform(0.7, 1.2)) if rng.random() < 0.25 else 0.0,
        wainscot_colour=wains,
        tray_z_m=float(rng.uniform(0.15, 0.4)) if rng.random() < 0.15 else 0.0)


def random_clutter(rng: np.random.Generator, width_m: float, height_m: float, length_m: float,
                   camera_x_m: float, seed: int = 0) -> Clutter:
    """A random cluttered corridor of this size (a camera at `camera_x_m` keeps door leaves
    at least 2 m ahead of it)."""
    wall = [_colour(rng, 110.0, 235.0), None]
    wall[1] = wall[0] if rng.random() < 0.6 else _colour(rng, 110.0, 235.0)
    floor = _colour(rng, 60.0, 200.0, 18.0)
    left, right = (_wall_style(rng, c, floor, height_m) for c in wall)
    if rng.random() < 0.7:                    # the same trim on both walls, as usual
        right = replace(left, colour=right.colour)
    doors: list[Door] = []
    posters = []
    door_h_max = min(2.2, height_m - 0.12)
    for side in (1, -1):
        x = float(rng.uniform(-1.0, 3.0))
        while x < length_m - 1.5:
            w = float(rng.uniform(0.75, 1.25))
            if rng.random() < 0.7 and x > 0.2:
                state = rng.choice(["closed", "open", "leaf"], p=[0.72, 0.18, 0.10])
                if state == "leaf" and x < camera_x_m + 2.0:
                    state = "closed"
                h = float(min(door_h_max, rng.uniform(1.9, 2.2)))
                leaf = float(rng.uniform(0.35, 1.2))
                if state == "leaf":           # the leaf leaves 55 % of the width free
                    w = min(w, 0.45 * width_m / math.sin(leaf))
                doors.append(Door(side, x, w, h, _colour(rng, 25.0, 220.0, 25.0),
                                  _colour(rng, 30.0, 230.0, 15.0), str(state),
                                  bool(rng.random() < 0.25), leaf))
            elif x > 0.2:
                pw, ph = float(rng.uniform(0.4, 1.2)), float(rng.uniform(0.4, 0.9))
                pz = float(rng.uniform(1.0, min(1.6, height_m - ph - 0.2)))  # bottom above floor
                posters.append((side, x, pz, pw, ph, _colour(rng, 30.0, 240.0, 40.0)))
            x += w + float(rng.uniform(0.8, 5.0))
    style = str(rng.choice(["tiles", "checker", "plain"], p=[0.55, 0.15, 0.30]))
    lights = str(rng.choice(["strip", "lamps", "none"], p=[0.4, 0.5, 0.1]))
    ceiling = _colour(rng, 170.0, 245.0, 6.0)
    # most corridors show their corners (lit faces differ); one in ten only faintly
    shades = _face_shades(rng, wall, floor, ceiling, 12.0 if rng.random() < 0.9 else 4.0)
    shadows = tuple((float(rng.uniform(camera_x_m, camera_x_m + 12.0)),
                     float(rng.uniform(-0.5, 0.5) * width_m), float(rng.uniform(0.5, 3.0)),
                     float(rng.uniform(0.2, 0.8)), float(rng.uniform(0.0, math.pi)))
                    for _ in range(int(rng.integers(0, 4))))
    return Clutter(
        left=left, right=right, doors=tuple(doors), posters=tuple(posters),
        floor_colour=floor, floor_style=style, tile_m=float(rng.uniform(0.3, 0.65)),
        grout_colour=_colour(rng, 50.0, 200.0, 10.0),
        border_m=float(rng.uniform(0.08, 0.25)) if style == "plain" and rng.random() < 0.5
        else 0.0,
        border_colour=_contrasting(rng, floor, min_diff=35.0),
        ceiling_colour=ceiling,
        ceiling_panels_m=float(rng.uniform(0.5, 1.2)) if rng.random() < 0.6 else 0.0,
        lights=lights, light_rows=int(rng.integers(1, 3)),
        light_width_m=float(rng.uniform(0.08, 0.4)), face_shade=shades,
        falloff_m=float(rng.uniform(10.0, 30.0)), light_pool=float(rng.uniform(0.0, 0.25)),
        light_period_m=float(rng.uniform(2.0, 4.0)), shadows=shadows,
        corner_shadow=float(rng.uniform(0.0, 0.25)),
        vignette=float(rng.uniform(0.0, 0.35)) if rng.random() < 0.5 else 0.0,
        half_width_m=width_m / 2, seed=seed)


def _face_shades(rng: np.random.Generator, wall: list, floor: Colour, ceiling: Colour,
                 min_contrast: float) -> tuple[float, float, float, float, float, float]:
    """Brightness of (left, right, floor, ceiling, end, entrance), redrawn until every
    corner shows at least `min_contrast` grey levels between the faces it joins."""
    for _ in range(200):
        left, right = rng.uniform(0.75, 1.0, 2)
        floor_s, ceiling_s = rng.uniform(0.6, 1.0), rng.uniform(0.55, 0.9)
        lum = [np.mean(wall[0]) * left, np.mean(wall[1]) * right, np.mean(floor) * floor_s,
               np.mean(ceiling) * ceiling_s]
        if min(abs(lum[w] - lum[f]) for w in (0, 1) for f in (2, 3)) >= min_contrast:
            break
    return (float(left), float(right), float(floor_s), float(ceiling_s), 0.8, 0.8)


# --- painting --------------------------------------------------------------------------------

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
    tex[:] = _colour(rng, 110.0, 220.0)
    tex += grain(rng, (rows, cols), 3.0)[:, :, None]
    door_w = round(1.2 * ppm)
    left = (cols - door_w) // 2
    _rect(tex, left, rows - round(min(2.1, scene.height_m - 0.1) * ppm), left + door_w,
          rows - 1, _colour(rng, 40.0, 160.0))
    return tex
