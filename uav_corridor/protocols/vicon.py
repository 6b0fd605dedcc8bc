"""Vicon Tracker "UDP Object Stream" datagrams (encode and decode).

Layout (little-endian, packed), as Vicon Tracker sends it and as public parsers such as
ipab-slmc/vicon_bridge_udp read it:

    uint32 frame_number
    uint8  items_in_block
    per item:
        uint8   item_id          (0 = object)
        uint16  item_data_size   (72)
        char    object_name[24]  (NUL-padded)
        double  translation x, y, z   [mm]
        double  rotation x, y, z      [rad], Euler XYZ: R = Rx(rx) @ Ry(ry) @ Rz(rz)

An object Vicon cannot see (occluded) is sent with all six values exactly zero. Tracker
fills a datagram up to its configured size (typically 1024 bytes).
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

HEADER = struct.Struct("<IB")
ITEM_HEADER = struct.Struct("<BH")
OBJECT_DATA = struct.Struct("<24s6d")
OBJECT_ITEM_ID = 0
OBJECT_DATA_SIZE = OBJECT_DATA.size  # 72
MAX_DATAGRAM_BYTES = 1024
NAME_BYTES = 24
#: rotation order of the Euler angles, for scipy (intrinsic X then Y then Z: Rx @ Ry @ Rz)
EULER_ORDER = "XYZ"


class ViconPacketError(ValueError):
    """A datagram that is not a valid Vicon object-stream packet."""


@dataclass(frozen=True)
class ViconObject:
    """One tracked object as sent: translation in mm, Euler XYZ rotation in rad."""

    name: str
    translation_mm: tuple[float, float, float]
    rotation_xyz_rad: tuple[float, float, float]

    @property
    def occluded(self) -> bool:
        return not any(self.translation_mm) and not any(self.rotation_xyz_rad)

    @property
    def position_m(self) -> np.ndarray:
        return np.asarray(self.translation_mm, float) * 1e-3

    def quaternion_xyzw(self) -> np.ndarray:
        """Body -> Vicon world rotation as a unit quaternion (x, y, z, w), w >= 0.

        q = qx(rx) * qy(ry) * qz(rz) written out: the same as scipy's
        `from_euler("XYZ", ...)` (tested) at a tenth of its cost, which matters at 100 Hz per
        object in the bridge.
        """
        hx, hy, hz = (0.5 * a for a in self.rotation_xyz_rad)
        cx, sx, cy, sy = math.cos(hx), math.sin(hx), math.cos(hy), math.sin(hy)
        cz, sz = math.cos(hz), math.sin(hz)
        w = cx * cy * cz - sx * sy * sz
        x = sx * cy * cz + cx * sy * sz
        y = cx * sy * cz - sx * cy * sz
        z = cx * cy * sz + sx * sy * cz
        q = np.array([x, y, z, w])
        return -q if w < 0 else q

    @classmethod
    def from_pose(cls, name: str, position_m: Sequence[float],
                  quaternion_xyzw: Sequence[float]) -> ViconObject:
        """From a position (m) and a body -> world quaternion (x, y, z, w).

        The Euler XYZ angles of R = Rx Ry Rz are read off the matrix entries in closed form
        (ry = asin(R02), rx = atan2(-R12, R22), rz = atan2(-R01, R00)): the same as scipy's
        `as_euler("XYZ")` away from gimbal lock (tested), and cheap enough for a 100 Hz sender.
        """
        x, y, z, w = (float(v) for v in quaternion_xyzw)
        n = math.sqrt(x * x + y * y + z * z + w * w)
        if not n > 0 or not math.isfinite(n):
            raise ViconPacketError(f"invalid quaternion {tuple(quaternion_xyzw)}")
        x, y, z, w = x / n, y / n, z / n, w / n
        r00 = 1 - 2 * (y * y + z * z)
        r01 = 2 * (x * y - z * w)
        r02 = 2 * (x * z + y * w)
        r12 = 2 * (y * z - x * w)
        r22 = 1 - 2 * (x * x + y * y)
        ry = math.asin(max(-1.0, min(1.0, r02)))
        rx = math.atan2(-r12, r22)
        rz = math.atan2(-r01, r00)
        return cls(name, tuple(float(v) * 1e3 for v in position_m), (rx, ry, rz))

    @classmethod
    def occluded_object(cls, name: str) -> ViconObject:
        return cls(name, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))


@dataclass(frozen=True)
class ViconPacket:
    frame_number: int
    objects: tuple[ViconObject, ...]


def encode(packet: ViconPacket, pad_to: int = 0) -> bytes:
    """Build a datagram; `pad_to` > 0 pads with zeros to that size as Tracker does."""
    if not 0 <= packet.frame_number < 2**32:
        raise ViconPacketError(f"frame number {packet.frame_number} does not fit in uint32")
    if len(packet.objects) > 255:
        raise ViconPacketError("at most 255 items fit in one block")
    parts = [HEADER.pack(packet.frame_number, len(packet.objects))]
    for obj in packet.objects:
        name = obj.name.encode("utf-8")
        if len(name) >= NAME_BYTES:
            raise ViconPacketError(f"object name {obj.name!r} longer than {NAME_BYTES - 1} bytes")
        parts.append(ITEM_HEADER.pack(OBJECT_ITEM_ID, OBJECT_DATA_SIZE))
        parts.append(OBJECT_DATA.pack(name, *obj.translation_mm, *obj.rotation_xyz_rad))
    data = b"".join(parts)
    if pad_to:
        if len(data) > pad_to:
            raise ViconPacketError(f"{len(data)} bytes do not fit in a {pad_to}-byte datagram")
        data += bytes(pad_to - len(data))
    return data


def decode(data: bytes) -> ViconPacket:
    """Parse a datagram; raises ViconPacketError for anything malformed.

    Trailing zero padding is accepted; items of an unknown id are skipped by their size.
    """
    if len(data) > 65507:
        raise ViconPacketError(f"datagram of {len(data)} bytes is larger than UDP allows")
    if len(data) < HEADER.size:
        raise ViconPacketError(f"datagram of {len(data)} bytes is shorter than the header")
    frame_number, n_items = HEADER.unpack_from(data, 0)
    offset = HEADER.size
    objects = []
    for index in range(n_items):
        if offset + ITEM_HEADER.size > len(data):
            raise ViconPacketError(f"truncated at item {index} header (offset {offset})")
        item_id, size = ITEM_HEADER.unpack_from(data, offset)
        offset += ITEM_HEADER.size
        if offset + size > len(data):
            raise ViconPacketError(f"item {index} of {size} bytes runs past the datagram")
        if item_id == OBJECT_ITEM_ID:
            if size != OBJECT_DATA_SIZE:
                raise ViconPacketError(f"object item {index} has size {size}, expected 72")
            raw_name, *values = OBJECT_DATA.unpack_from(data, offset)
            if not all(np.isfinite(values)):
                raise ViconPacketError(f"object item {index} has non-finite values")
            name = raw_name.split(b"\0", 1)[0].decode("utf-8", errors="replace")
            if not name:
                raise ViconPacketError(f"object item {index} has an empty name")
            objects.append(ViconObject(name, tuple(values[:3]), tuple(values[3:])))
        offset += size
    if any(data[offset:]):
        raise ViconPacketError(f"{len(data) - offset} unexpected non-zero trailing bytes")
    return ViconPacket(frame_number, tuple(objects))
