"""Helpers shared by the simulator tests."""

from __future__ import annotations

import struct
from collections.abc import Callable, Iterator

import numpy as np
import pytest
from scipy.spatial.transform import Rotation


def _decode_vicon(data: bytes) -> tuple[int, list[tuple[str, np.ndarray, np.ndarray]]]:
    """Independent decoder of the Vicon Tracker UDP object stream, from the byte layout:
    <I frame, B items, then per item <B id, H size, 24s name, 6d (mm, mm, mm, rad x3)>."""
    frame, count = struct.unpack_from("<IB", data, 0)
    offset, objects = 5, []
    for _ in range(count):
        item_id, size = struct.unpack_from("<BH", data, offset)
        offset += 3
        assert item_id == 0 and size == 72
        name, *values = struct.unpack_from("<24s6d", data, offset)
        offset += size
        objects.append((name.rstrip(b"\0").decode(), np.array(values[:3]) / 1000.0,
                        np.array(values[3:])))
    assert not any(data[offset:])
    return frame, objects


def _vicon_rotation(euler_xyz: np.ndarray) -> Rotation:
    """R = Rx(rx) Ry(ry) Rz(rz), built from the three elementary rotations."""
    rx, ry, rz = euler_xyz
    return (Rotation.from_rotvec([rx, 0, 0]) * Rotation.from_rotvec([0, ry, 0])
            * Rotation.from_rotvec([0, 0, rz]))


@pytest.fixture
def decode_vicon() -> Callable[[bytes], tuple[int, list[tuple[str, np.ndarray, np.ndarray]]]]:
    return _decode_vicon


@pytest.fixture
def vicon_rotation() -> Callable[[np.ndarray], Rotation]:
    return _vicon_rotation


class Transmitter:
    """The ground station's radio as the radio_bridge drives it: commands -> DSM frames."""

    def __init__(self, port: int, fmt: str = "DSM2_2048_11MS") -> None:
        import socket

        from uav_corridor.protocols import dsm
        from uav_corridor.protocols.rc import StickMapping

        self._dsm = dsm
        self.fmt = dsm.DsmFormat[fmt]
        self.sticks = StickMapping()
        self.port = port
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)

    def send(self, roll: float = 0.0, pitch: float = 0.0, yaw_rate: float = 0.0,
             thrust: float = 0.0, armed: bool = True) -> None:
        from uav_corridor.common.command import AttitudeThrustCommand

        us = self.sticks.command_to_us(AttitudeThrustCommand(0.0, roll, pitch, yaw_rate,
                                                             thrust, armed))
        counts = {ch: self._dsm.PX4.to_count(v, self.fmt.bits) for ch, v in us.items()}
        for frame in self._dsm.encode_frames(counts, self.fmt):
            self.sock.sendto(frame, ("127.0.0.1", self.port))

    def raw(self, data: bytes) -> None:
        self.sock.sendto(data, ("127.0.0.1", self.port))

    def close(self) -> None:
        self.sock.close()


@pytest.fixture
def transmitter_factory() -> Iterator[Callable[..., Transmitter]]:
    made: list[Transmitter] = []

    def make(port: int, fmt: str = "DSM2_2048_11MS") -> Transmitter:
        made.append(Transmitter(port, fmt))
        return made[-1]

    yield make
    for tx in made:
        tx.close()
