"""The corridor joined to the MOCA room, as a list of boxes (pure), and its PyBullet bodies.

World frame: REP-103 ENU (the MOCA room's Vicon frame). The corridor comes from
`CorridorGeometry` (so every node given the same parameters agrees with the sim): floor,
ceiling and side walls are slabs outside its interior, closed by an end wall. The room is an
axis-aligned box; when the corridor's entrance lies on one of the room's walls and the
corridor leaves that wall at right angles, the wall gets an opening of the corridor's
cross-section, joining the two volumes. Decoration: baseboards along the bottom of both
walls, doors alternating left/right, ceiling lights on the centre line, a two-tone tile
checkerboard on the corridor floor. Structural slabs collide; decorations are visual only
(thin, flush with the surfaces).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

from uav_corridor.common.corridor import CorridorGeometry
from uav_corridor.util.config import param

Rgba = tuple[float, float, float, float]

# Colours chosen for luminance contrast under the renderer's light (camera.LIGHT): the
# corridor's edges must stand out in a grey image, as they do in a real corridor.
FLOOR_RGBA: Rgba = (0.32, 0.31, 0.30, 1.0)
TILE_RGBA: Rgba = (0.40, 0.39, 0.37, 1.0)
WALL_RGBA: Rgba = (0.78, 0.72, 0.60, 1.0)
CEILING_RGBA: Rgba = (0.90, 0.90, 0.88, 1.0)
BASEBOARD_RGBA: Rgba = (0.15, 0.11, 0.08, 1.0)
DOOR_RGBA: Rgba = (0.42, 0.27, 0.15, 1.0)
LIGHT_RGBA: Rgba = (1.0, 1.0, 1.0, 1.0)
ROOM_FLOOR_RGBA: Rgba = (0.15, 0.15, 0.16, 1.0)
ROOM_WALL_RGBA: Rgba = (0.25, 0.25, 0.27, 1.0)
ROOM_CEILING_RGBA: Rgba = (0.35, 0.35, 0.35, 1.0)

#: kinds of box that count as the floor (touchdown detection)
FLOOR_KINDS = ("floor", "room_floor")
#: long corridor slabs are drawn as pieces at most this long: PyBullet's CPU renderer scans
#: each triangle's bounding box, and the two triangles of a 12 m wall face seen at a grazing
#: angle cover half the image (measured: 35 -> 19 ms a frame at 320x240 in the default world)
VISUAL_SEGMENT_M = 2.0


class WorldError(ValueError):
    """World parameters that do not describe a buildable room and corridor."""


@dataclass(frozen=True)
class RoomConfig:
    min_m: tuple[float, ...] = param((-4.0, -4.0, 0.0), "MOCA room interior corner, min x y z "
                                     "(world ENU)", unit="m")
    max_m: tuple[float, ...] = param((4.0, 4.0, 4.0), "MOCA room interior corner, max x y z "
                                     "(world ENU)", unit="m")
    capture_volume: bool = param(False, "the Vicon system covers only the room and the "
                                 "corridor's first capture_into_corridor_m (outside it the "
                                 "object is sent occluded); false: tracked everywhere")
    capture_into_corridor_m: float = param(0.5, "how far the room's capture volume reaches "
                                           "into the corridor past its entrance", min=0.0,
                                           max=100.0, unit="m")


@dataclass(frozen=True)
class CaptureVolume:
    """Where the MOCA room's Vicon system sees the vehicle: the room's interior box (world
    frame) and the corridor's first `into_corridor_m` (corridor frame, whole cross-section).
    The corridor piece counts only when the corridor opens into the room."""

    room_min_m: tuple[float, float, float]
    room_max_m: tuple[float, float, float]
    corridor: CorridorGeometry | None = None
    into_corridor_m: float = 0.0

    def contains(self, position_m: tuple[float, float, float]) -> bool:
        if all(a <= v <= b for a, v, b in zip(self.room_min_m, position_m, self.room_max_m,
                                              strict=True)):
            return True
        c = self.corridor
        if c is None or self.into_corridor_m <= 0:
            return False
        x, y, z = (float(v) for v in c.to_corridor(position_m))
        return 0.0 <= x <= self.into_corridor_m and abs(y) <= c.half_width_m and \
            abs(z) <= c.half_height_m


def capture_volume(room: RoomConfig, corridor: CorridorGeometry) -> CaptureVolume | None:
    """The room's capture volume (None when `room.capture_volume` is off: tracked
    everywhere); it reaches into the corridor only when the corridor joins the room."""
    if not room.capture_volume:
        return None
    _, joined = room_boxes(room, corridor, 0.1)
    lo = tuple(float(v) for v in room.min_m)
    hi = tuple(float(v) for v in room.max_m)
    return CaptureVolume(lo, hi, corridor if joined else None,  # type: ignore[arg-type]
                         room.capture_into_corridor_m)


@dataclass(frozen=True)
class DecorConfig:
    wall_thickness_m: float = param(0.1, "thickness of walls, floor and ceiling slabs",
                                    min=0.01, max=1.0, unit="m")
    tile_size_m: float = param(0.5, "floor tile edge (two-tone checkerboard); 0 = no tiles",
                               min=0.0, max=5.0, unit="m")
    door_spacing_m: float = param(4.0, "distance between doors (alternating walls); 0 = none",
                                  min=0.0, max=100.0, unit="m")
    door_width_m: float = param(0.9, "door width", min=0.1, max=5.0, unit="m")
    door_height_m: float = param(2.0, "door height (capped below the ceiling)", min=0.1,
                                 max=10.0, unit="m")
    light_spacing_m: float = param(2.0, "distance between ceiling lights; 0 = none", min=0.0,
                                   max=100.0, unit="m")
    baseboard_height_m: float = param(0.1, "baseboard height; 0 = none", min=0.0, max=1.0,
                                      unit="m")


@dataclass(frozen=True)
class Box:
    """A box: centre and half extents (metres) in its own frame, yawed about world z."""

    name: str
    kind: str
    centre_m: tuple[float, float, float]
    half_extents_m: tuple[float, float, float]
    yaw_rad: float
    rgba: Rgba
    collide: bool
    visible: bool = True


@dataclass(frozen=True)
class WorldSpec:
    boxes: tuple[Box, ...]
    joined: bool  # the corridor opens into the room through one of its walls


def _corridor_box(corridor: CorridorGeometry, name: str, kind: str,
                  centre_c: tuple[float, float, float], half: tuple[float, float, float],
                  rgba: Rgba, collide: bool) -> Box:
    centre = tuple(float(v) for v in corridor.to_world(centre_c))
    return Box(name, kind, centre, half, corridor.yaw_rad, rgba, collide)  # type: ignore[arg-type]


def _slab(corridor: CorridorGeometry, name: str, kind: str, y_m: float, z_m: float,
          half_yz: tuple[float, float], rgba: Rgba) -> list[Box]:
    """A slab along the whole corridor: one collision box, drawn as short visual pieces."""
    length = corridor.length_m
    out = [replace(_corridor_box(corridor, name, kind, (length / 2, y_m, z_m),
                                 (length / 2, *half_yz), rgba, True), visible=False)]
    pieces = max(1, math.ceil(length / VISUAL_SEGMENT_M - 1e-9))
    half = length / (2 * pieces)
    for k in range(pieces):
        out.append(_corridor_box(corridor, f"{name}_{k}", kind, ((2 * k + 1) * half, y_m, z_m),
                                 (half, *half_yz), rgba, False))
    return out


def corridor_boxes(corridor: CorridorGeometry, decor: DecorConfig) -> list[Box]:
    """Slabs and decoration of the corridor (corridor frame -> world)."""
    length, hw, hh, t = corridor.length_m, corridor.half_width_m, corridor.half_height_m, \
        decor.wall_thickness_m
    mid = length / 2
    out = [
        *_slab(corridor, "corridor_floor", "floor", 0.0, -hh - t / 2, (hw + t, t / 2),
               FLOOR_RGBA),
        *_slab(corridor, "corridor_ceiling", "ceiling", 0.0, hh + t / 2, (hw + t, t / 2),
               CEILING_RGBA),
        *_slab(corridor, "corridor_wall_left", "wall", hw + t / 2, 0.0, (t / 2, hh), WALL_RGBA),
        *_slab(corridor, "corridor_wall_right", "wall", -hw - t / 2, 0.0, (t / 2, hh),
               WALL_RGBA),
        _corridor_box(corridor, "corridor_end_wall", "wall", (length + t / 2, 0.0, 0.0),
                      (t / 2, hw + t, hh + t), WALL_RGBA, True),
    ]
    skin = 0.005  # decorations stand this far proud of their surface
    if decor.baseboard_height_m > 0:
        bh = min(decor.baseboard_height_m, corridor.height_m / 2)
        for side, sign in (("left", 1.0), ("right", -1.0)):
            out.append(_corridor_box(corridor, f"baseboard_{side}", "baseboard",
                                     (mid, sign * (hw - skin), -hh + bh / 2),
                                     (mid, skin, bh / 2), BASEBOARD_RGBA, False))
    if decor.door_spacing_m > 0:
        door_h = min(decor.door_height_m, corridor.height_m - 0.2)
        half_w = decor.door_width_m / 2
        k, x = 0, decor.door_spacing_m / 2
        while x + half_w <= length - 0.1 and door_h > 0:
            sign = 1.0 if k % 2 == 0 else -1.0
            out.append(_corridor_box(corridor, f"door_{k}", "door",
                                     (x, sign * (hw - 2 * skin), -hh + door_h / 2),
                                     (half_w, 2 * skin, door_h / 2), DOOR_RGBA, False))
            k, x = k + 1, x + decor.door_spacing_m
    if decor.light_spacing_m > 0:
        k, x = 0, decor.light_spacing_m / 2
        while x + 0.3 <= length:
            out.append(_corridor_box(corridor, f"light_{k}", "light", (x, 0.0, hh - skin),
                                     (0.3, min(0.15, hw / 2), skin), LIGHT_RGBA, False))
            k, x = k + 1, x + decor.light_spacing_m
    if decor.tile_size_m > 0:
        ts = decor.tile_size_m
        nx, ny = math.ceil(length / ts - 1e-9), math.ceil(corridor.width_m / ts - 1e-9)
        for i in range(nx):
            for j in range(ny):
                if (i + j) % 2:
                    continue
                x0, x1 = i * ts, min(length, (i + 1) * ts)
                y0, y1 = -hw + j * ts, min(hw, -hw + (j + 1) * ts)
                out.append(_corridor_box(corridor, f"tile_{i}_{j}", "tile",
                                         ((x0 + x1) / 2, (y0 + y1) / 2, -hh + skin / 2),
                                         ((x1 - x0) / 2, (y1 - y0) / 2, skin / 2),
                                         TILE_RGBA, False))
    return out


def _split_wall(name: str, axis: int, plane: float, u_range: tuple[float, float],
                z_range: tuple[float, float], t: float, sign: float,
                hole: tuple[float, float, float, float] | None) -> list[Box]:
    """A vertical room wall (normal along world `axis`), minus an optional rectangular hole
    (u0, u1, z0, z1) in its own (u along the wall, z) coordinates."""
    pieces = [(u_range[0], u_range[1], z_range[0], z_range[1])]
    if hole is not None:
        u0, u1, z0, z1 = hole
        pieces = [(u_range[0], u_range[1], z_range[0], z0),
                  (u_range[0], u_range[1], z1, z_range[1]),
                  (u_range[0], u0, z0, z1), (u1, u_range[1], z0, z1)]
    out = []
    for k, (a0, a1, b0, b1) in enumerate(pieces):
        if a1 - a0 <= 1e-6 or b1 - b0 <= 1e-6:
            continue
        normal = plane + sign * t / 2
        u_mid, z_mid = (a0 + a1) / 2, (b0 + b1) / 2
        centre = (normal, u_mid, z_mid) if axis == 0 else (u_mid, normal, z_mid)
        half = (t / 2, (a1 - a0) / 2, (b1 - b0) / 2) if axis == 0 else \
            ((a1 - a0) / 2, t / 2, (b1 - b0) / 2)
        out.append(Box(f"{name}_{k}", "room_wall", centre, half, 0.0, ROOM_WALL_RGBA, True))
    return out


def room_boxes(room: RoomConfig, corridor: CorridorGeometry,
               thickness_m: float) -> tuple[list[Box], bool]:
    """The room's six slabs, with the corridor's opening cut where it joins; (boxes, joined)."""
    if len(room.min_m) != 3 or len(room.max_m) != 3:
        raise WorldError("room.min_m and room.max_m need 3 values each")
    lo, hi, t = room.min_m, room.max_m, thickness_m
    if not all(h > low for low, h in zip(lo, hi, strict=True)):
        raise WorldError(f"room.max_m {hi} must exceed room.min_m {lo} on every axis")
    direction = (math.cos(corridor.yaw_rad), math.sin(corridor.yaw_rad))
    entrance = corridor.origin_m
    floor_z = entrance[2] - corridor.half_height_m
    hole_z = (floor_z, entrance[2] + corridor.half_height_m)
    walls = []  # (name, axis, plane, outward sign)
    for axis in (0, 1):
        walls.append((f"room_wall_{'xy'[axis]}min", axis, lo[axis], -1.0))
        walls.append((f"room_wall_{'xy'[axis]}max", axis, hi[axis], 1.0))
    joined = False
    out = []
    for name, axis, plane, sign in walls:
        other = 1 - axis
        u_range = (lo[other] - t, hi[other] + t)
        hole = None
        leaves = abs(direction[axis] - sign) < 1e-6
        if leaves and abs(entrance[axis] - plane) < 1e-6:
            centre = entrance[other]
            hole = (centre - corridor.half_width_m, centre + corridor.half_width_m, *hole_z)
            inside = u_range[0] < hole[0] and hole[1] < u_range[1] and \
                lo[2] <= hole_z[0] and hole_z[1] <= hi[2]
            if not inside:
                raise WorldError(f"the corridor's entrance does not fit in {name}")
            joined = True
        out.extend(_split_wall(name, axis, plane, u_range, (lo[2], hi[2]), t, sign, hole))
    cx, cy = (lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2
    half_xy = ((hi[0] - lo[0]) / 2 + t, (hi[1] - lo[1]) / 2 + t)
    out.append(Box("room_floor", "room_floor", (cx, cy, lo[2] - t / 2), (*half_xy, t / 2), 0.0,
                   ROOM_FLOOR_RGBA, True))
    out.append(Box("room_ceiling", "ceiling", (cx, cy, hi[2] + t / 2), (*half_xy, t / 2), 0.0,
                   ROOM_CEILING_RGBA, True))
    return out, joined


def build_world_spec(corridor: CorridorGeometry, room: RoomConfig,
                     decor: DecorConfig) -> WorldSpec:
    boxes, joined = room_boxes(room, corridor, decor.wall_thickness_m)
    boxes.extend(corridor_boxes(corridor, decor))
    return WorldSpec(tuple(boxes), joined)


def create_bodies(pybullet: Any, client: int, spec: WorldSpec, *, physics: bool
                  ) -> dict[int, Box]:
    """Create one static body per box in a PyBullet client; body id -> box.

    `physics=True` creates the colliding boxes only (the physics client never renders);
    `physics=False` the visible ones only, without collision shapes (the renderer's client).
    """
    p = pybullet
    bodies: dict[int, Box] = {}
    for box in spec.boxes:
        if (box.collide if physics else box.visible) is False:
            continue
        visual = -1 if physics else p.createVisualShape(
            p.GEOM_BOX, halfExtents=box.half_extents_m, rgbaColor=box.rgba,
            physicsClientId=client)
        collision = p.createCollisionShape(p.GEOM_BOX, halfExtents=box.half_extents_m,
                                           physicsClientId=client) if physics else -1
        body = p.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=collision,
                                 baseVisualShapeIndex=visual, basePosition=box.centre_m,
                                 baseOrientation=p.getQuaternionFromEuler((0, 0, box.yaw_rad)),
                                 physicsClientId=client)
        bodies[body] = box
    return bodies
