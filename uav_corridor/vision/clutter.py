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

`vision.clutter_paint.clutter_textures(scene, clutter)` paints the faces; `Panel`s are the
3-D door leaves the ray caster intersects itself.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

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


def random_colour(rng: np.random.Generator, low: float, high: float,
                  tint: float = 12.0) -> Colour:
    """A grey of brightness uniform in [low, high] with a tint of `tint` per channel (BGR)."""
    base = rng.uniform(low, high)
    return tuple(float(np.clip(base + rng.normal(0.0, tint), 0, 255)) for _ in range(3))


def _contrasting(rng: np.random.Generator, *others: Colour, min_diff: float = 45.0) -> Colour:
    for _ in range(50):
        c = random_colour(rng, 20.0, 235.0, 20.0)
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
    wall = [random_colour(rng, 110.0, 235.0), None]
    wall[1] = wall[0] if rng.random() < 0.6 else random_colour(rng, 110.0, 235.0)
    floor = random_colour(rng, 60.0, 200.0, 18.0)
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
                doors.append(Door(side, x, w, h, random_colour(rng, 25.0, 220.0, 25.0),
                                  random_colour(rng, 30.0, 230.0, 15.0), str(state),
                                  bool(rng.random() < 0.25), leaf))
            elif x > 0.2:
                pw, ph = float(rng.uniform(0.4, 1.2)), float(rng.uniform(0.4, 0.9))
                pz = float(rng.uniform(1.0, min(1.6, height_m - ph - 0.2)))  # bottom above floor
                posters.append((side, x, pz, pw, ph, random_colour(rng, 30.0, 240.0, 40.0)))
            x += w + float(rng.uniform(0.8, 5.0))
    style = str(rng.choice(["tiles", "checker", "plain"], p=[0.55, 0.15, 0.30]))
    lights = str(rng.choice(["strip", "lamps", "none"], p=[0.4, 0.5, 0.1]))
    ceiling = random_colour(rng, 170.0, 245.0, 6.0)
    # most corridors show their corners (lit faces differ); one in ten only faintly
    shades = _face_shades(rng, wall, floor, ceiling, 12.0 if rng.random() < 0.9 else 4.0)
    shadows = tuple((float(rng.uniform(camera_x_m, camera_x_m + 12.0)),
                     float(rng.uniform(-0.5, 0.5) * width_m), float(rng.uniform(0.5, 3.0)),
                     float(rng.uniform(0.2, 0.8)), float(rng.uniform(0.0, math.pi)))
                    for _ in range(int(rng.integers(0, 4))))
    return Clutter(
        left=left, right=right, doors=tuple(doors), posters=tuple(posters),
        floor_colour=floor, floor_style=style, tile_m=float(rng.uniform(0.3, 0.65)),
        grout_colour=random_colour(rng, 50.0, 200.0, 10.0),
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
