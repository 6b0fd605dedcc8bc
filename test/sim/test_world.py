"""The corridor + MOCA room world: geometry from CorridorGeometry, the opening, decoration."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uav_corridor.common.corridor import CorridorGeometry
from uav_corridor.sim.world import (
    Box,
    DecorConfig,
    RoomConfig,
    WorldError,
    build_world_spec,
    capture_volume,
)

DEFAULT = CorridorGeometry()


def inside(box: Box, point: np.ndarray, margin: float = 0.0) -> bool:
    c, s = math.cos(box.yaw_rad), math.sin(box.yaw_rad)
    d = np.asarray(point, float) - box.centre_m
    local = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1], d[2]])
    return bool(np.all(np.abs(local) <= np.asarray(box.half_extents_m) - margin))


def solid(spec_boxes: tuple[Box, ...], point: np.ndarray, margin: float = 1e-6) -> list[str]:
    return [b.name for b in spec_boxes if b.collide and inside(b, point, margin)]


@pytest.mark.parametrize("corridor", [
    DEFAULT,
    CorridorGeometry(origin_m=(30.0, -5.0, 2.0), yaw_rad=0.6, length_m=8.0, width_m=1.6,
                     height_m=3.0),
])
def test_corridor_interior_is_free_and_bounded_where_the_geometry_says(
        corridor: CorridorGeometry) -> None:
    spec = build_world_spec(corridor, RoomConfig(), DecorConfig())
    rng = np.random.default_rng(1)
    for _ in range(400):  # anywhere strictly inside the corridor is free space
        p = (rng.uniform(0.01, corridor.length_m - 0.01),
             rng.uniform(-corridor.half_width_m + 0.01, corridor.half_width_m - 0.01),
             rng.uniform(-corridor.half_height_m + 0.01, corridor.half_height_m - 0.01))
        assert not solid(spec.boxes, corridor.to_world(p)), p
    mid = corridor.length_m / 2
    hw, hh = corridor.half_width_m, corridor.half_height_m
    for p, expected in (((mid, hw + 0.02, 0.0), "corridor_wall_left"),
                        ((mid, -hw - 0.02, 0.0), "corridor_wall_right"),
                        ((mid, 0.0, -hh - 0.02), "corridor_floor"),
                        ((mid, 0.0, hh + 0.02), "corridor_ceiling"),
                        ((corridor.length_m + 0.02, 0.0, 0.0), "corridor_end_wall")):
        assert expected in solid(spec.boxes, corridor.to_world(p)), expected


def test_corridor_opens_into_the_room_through_its_wall() -> None:
    spec = build_world_spec(DEFAULT, RoomConfig(), DecorConfig())
    assert spec.joined
    entrance = np.array(DEFAULT.origin_m)
    for dy, dz in ((0, 0), (0.9, 1.1), (-0.9, -1.1)):  # the whole cross-section is open
        assert not solid(spec.boxes, entrance + np.array([0.05, dy, dz]))
    for p in ((4.05, 2.0, 1.0), (4.05, 0.0, 3.5), (4.05, -3.0, 0.5)):  # the rest is wall
        assert solid(spec.boxes, p), p
    rng = np.random.default_rng(2)
    for _ in range(300):  # the room interior is free
        assert not solid(spec.boxes, rng.uniform((-3.99, -3.99, 0.01), (3.99, 3.99, 3.99)))
    assert solid(spec.boxes, (0.0, 0.0, -0.02)) == ["room_floor"]


def test_a_corridor_away_from_the_walls_stands_alone() -> None:
    corridor = CorridorGeometry(origin_m=(20.0, 0.0, 1.25), yaw_rad=0.3)
    spec = build_world_spec(corridor, RoomConfig(), DecorConfig())
    assert not spec.joined
    assert solid(spec.boxes, (4.05, 0.0, 1.25))  # the room wall is whole


def test_corridor_leaving_along_minus_y_cuts_that_wall() -> None:
    corridor = CorridorGeometry(origin_m=(1.0, -4.0, 1.25), yaw_rad=-math.pi / 2)
    spec = build_world_spec(corridor, RoomConfig(), DecorConfig())
    assert spec.joined
    assert not solid(spec.boxes, (1.0, -4.05, 1.25))
    assert solid(spec.boxes, (-2.0, -4.05, 1.25))


@pytest.mark.parametrize(("room", "match"), [
    (RoomConfig(min_m=(-4.0, -4.0, 0.0), max_m=(4.0, 0.5, 4.0)), "does not fit in"),
    (RoomConfig(min_m=(-4.0, -4.0), max_m=(4.0, 4.0, 4.0)), "need 3 values"),
    (RoomConfig(min_m=(5.0, -4.0, 0.0), max_m=(4.0, 4.0, 4.0)), "must exceed"),
])
def test_impossible_rooms_are_rejected(room: RoomConfig, match: str) -> None:
    with pytest.raises(WorldError, match=match):
        build_world_spec(DEFAULT, room, DecorConfig())


def test_decoration_is_visual_and_sits_on_its_surfaces() -> None:
    spec = build_world_spec(DEFAULT, RoomConfig(), DecorConfig())
    kinds: dict[str, list[Box]] = {}
    for box in spec.boxes:
        kinds.setdefault(box.kind, []).append(box)
    for kind in ("tile", "door", "light", "baseboard"):
        assert kinds[kind] and not any(b.collide for b in kinds[kind])
    tiles = kinds["tile"]
    assert len(tiles) == 24 * 4 // 2  # 0.5 m checkerboard on 12 m x 2 m
    assert all(abs(t.centre_m[2] - t.half_extents_m[2]) < 1e-9 for t in tiles)  # on z = 0
    doors = kinds["door"]
    assert len(doors) == 3 and {np.sign(d.centre_m[1]) for d in doors} == {-1.0, 1.0}
    assert all(abs(d.centre_m[2] - d.half_extents_m[2]) < 1e-9 for d in doors)  # stand on floor
    lights = kinds["light"]
    assert all(abs(b.centre_m[2] + b.half_extents_m[2] - 2.5) < 1e-9 for b in lights)
    none = build_world_spec(DEFAULT, RoomConfig(), DecorConfig(
        tile_size_m=0, door_spacing_m=0, light_spacing_m=0, baseboard_height_m=0))
    assert {b.kind for b in none.boxes} <= {"floor", "ceiling", "wall", "room_wall",
                                             "room_floor"}


def test_the_capture_volume_is_the_room_and_the_corridors_first_half_metre() -> None:
    assert capture_volume(RoomConfig(), DEFAULT) is None  # off: tracked everywhere
    volume = capture_volume(RoomConfig(capture_volume=True), DEFAULT)
    assert volume is not None
    assert volume.contains((-3.9, 3.9, 3.9)) and volume.contains((4.0, 0.0, 1.25))
    hw, hh = DEFAULT.half_width_m, DEFAULT.half_height_m
    for dy, dz in ((0.0, 0.0), (hw - 0.01, hh - 0.01), (-hw + 0.01, -hh + 0.01)):
        assert volume.contains(DEFAULT.to_world((0.49, dy, dz)))
        assert not volume.contains(DEFAULT.to_world((0.51, dy, dz)))
    far = capture_volume(RoomConfig(capture_volume=True, capture_into_corridor_m=2.0), DEFAULT)
    assert far is not None and far.contains(DEFAULT.to_world((1.9, 0.0, 0.0)))
    # a yawed corridor leaving through the -y wall: its own frame decides
    corridor = CorridorGeometry(origin_m=(1.0, -4.0, 1.25), yaw_rad=-math.pi / 2)
    volume = capture_volume(RoomConfig(capture_volume=True), corridor)
    assert volume is not None and volume.contains((1.5, -4.4, 1.0))
    assert not volume.contains((1.5, -4.6, 1.0))
    # a corridor that does not open into the room is not covered at all
    alone = CorridorGeometry(origin_m=(20.0, 0.0, 1.25), yaw_rad=0.3)
    volume = capture_volume(RoomConfig(capture_volume=True), alone)
    assert volume is not None and not volume.contains(alone.to_world((0.1, 0.0, 0.0)))
