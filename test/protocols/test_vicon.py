"""Vicon UDP object stream: byte layout, rotation order, padding, malformed input."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uav_corridor.protocols import vicon


def reference_datagram(frame: int, objects: list[tuple[str, tuple[float, ...]]]) -> bytes:
    """Built from the published layout, independently of the encoder under test."""
    out = struct.pack("<IB", frame, len(objects))
    for name, values in objects:
        out += struct.pack("<BH", 0, 72) + name.encode().ljust(24, b"\0")
        out += struct.pack("<6d", *values)
    return out


def rx(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def ry(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def test_decode_reads_the_published_layout() -> None:
    data = reference_datagram(42, [("uav", (1000.0, -2500.0, 1250.0, 0.1, -0.2, 0.3)),
                                   ("wand", (0, 0, 0, 0, 0, 0))])
    packet = vicon.decode(data)
    assert packet.frame_number == 42
    assert [o.name for o in packet.objects] == ["uav", "wand"]
    uav, wand = packet.objects
    np.testing.assert_allclose(uav.position_m, [1.0, -2.5, 1.25])
    assert uav.rotation_xyz_rad == (0.1, -0.2, 0.3)
    assert not uav.occluded and wand.occluded


@pytest.mark.parametrize("angles", [(0.3, -0.4, 1.1), (3.0, 1.4, -2.9), (0.0, 0.0, 0.0),
                                    (-1.2, 0.7, 3.1)])
def test_rotation_is_euler_xyz_rx_ry_rz(angles: tuple[float, float, float]) -> None:
    obj = vicon.ViconObject("b", (0.0, 0.0, 0.0), angles)
    from scipy.spatial.transform import Rotation

    expected = rx(angles[0]) @ ry(angles[1]) @ rz(angles[2])
    np.testing.assert_allclose(Rotation.from_quat(obj.quaternion_xyzw()).as_matrix(), expected,
                               atol=1e-12)


def test_encode_matches_the_reference_layout_and_pads() -> None:
    obj = vicon.ViconObject("uav", (1.0, 2.0, 3.0), (0.1, 0.2, 0.3))
    data = vicon.encode(vicon.ViconPacket(7, (obj,)))
    assert data == reference_datagram(7, [("uav", (1.0, 2.0, 3.0, 0.1, 0.2, 0.3))])
    padded = vicon.encode(vicon.ViconPacket(7, (obj,)), pad_to=1024)
    assert len(padded) == 1024 and padded.startswith(data)
    assert vicon.decode(padded) == vicon.decode(data)


@pytest.mark.parametrize("seed", range(20))
def test_from_pose_matches_scipy_euler_xyz(seed: int) -> None:
    from scipy.spatial.transform import Rotation

    rot = Rotation.random(random_state=seed)
    obj = vicon.ViconObject.from_pose("b", (0.0, 0.0, 0.0), rot.as_quat())
    np.testing.assert_allclose(obj.rotation_xyz_rad, rot.as_euler("XYZ"), atol=1e-9)


def test_from_pose_round_trips() -> None:
    q = np.array([0.1, -0.3, 0.2, 0.9])
    q /= np.linalg.norm(q)
    obj = vicon.ViconObject.from_pose("uav", (0.5, -1.0, 2.0), q)
    back = vicon.decode(vicon.encode(vicon.ViconPacket(1, (obj,)))).objects[0]
    np.testing.assert_allclose(back.position_m, [0.5, -1.0, 2.0])
    np.testing.assert_allclose(abs(np.dot(back.quaternion_xyzw(), q)), 1.0, atol=1e-12)


@pytest.mark.parametrize("data, match", [
    (b"\x01\x00", "shorter than the header"),
    (reference_datagram(1, [("uav", (1, 2, 3, 0, 0, 0))])[:-5], "runs past the datagram"),
    (struct.pack("<IB", 1, 2) + struct.pack("<BH", 0, 72) + b"u".ljust(24, b"\0")
     + bytes(48), "truncated at item 1"),
    (struct.pack("<IBBH", 1, 1, 0, 40) + bytes(40), "has size 40, expected 72"),
    (reference_datagram(1, [("", (1, 2, 3, 0, 0, 0))]), "empty name"),
    (reference_datagram(1, [("u", (math.nan, 2, 3, 0, 0, 0))]), "non-finite"),
    (reference_datagram(1, [("u", (1, 2, 3, 0, 0, 0))]) + b"\x07", "trailing bytes"),
    (bytes(70000), "larger than UDP allows"),
])
def test_malformed_datagrams_raise_a_clear_error(data: bytes, match: str) -> None:
    with pytest.raises(vicon.ViconPacketError, match=match):
        vicon.decode(data)


def test_unknown_item_ids_are_skipped_by_their_size() -> None:
    data = struct.pack("<IB", 3, 2) + struct.pack("<BH", 9, 4) + b"abcd"
    data += struct.pack("<BH", 0, 72) + b"uav".ljust(24, b"\0") + struct.pack("<6d", 1, 2, 3,
                                                                             0, 0, 0)
    packet = vicon.decode(data)
    assert [o.name for o in packet.objects] == ["uav"]


@pytest.mark.parametrize("packet, match", [
    (vicon.ViconPacket(-1, ()), "uint32"),
    (vicon.ViconPacket(1, (vicon.ViconObject("x" * 24, (0, 0, 1), (0, 0, 0)),)), "longer than"),
])
def test_encode_rejects_what_does_not_fit(packet: vicon.ViconPacket, match: str) -> None:
    with pytest.raises(vicon.ViconPacketError, match=match):
        vicon.encode(packet)


@settings(max_examples=500, deadline=None)
@given(st.binary(max_size=400))
def test_decode_never_fails_other_than_cleanly(data: bytes) -> None:
    try:
        packet = vicon.decode(data)
    except vicon.ViconPacketError:
        return
    assert all(o.name for o in packet.objects)


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 2**32 - 1),
       st.lists(st.tuples(st.text(st.characters(min_codepoint=97, max_codepoint=122),
                                  min_size=1, max_size=23),
                          st.lists(st.floats(-1e6, 1e6), min_size=6, max_size=6)),
                max_size=13))
def test_encode_decode_round_trip(frame: int, items: list) -> None:
    objects = tuple(vicon.ViconObject(n, tuple(v[:3]), tuple(v[3:])) for n, v in items)
    assert vicon.decode(vicon.encode(vicon.ViconPacket(frame, objects), pad_to=1024)) == \
        vicon.ViconPacket(frame, objects)
