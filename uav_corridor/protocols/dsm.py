"""Spektrum DSM2/DSMX serial frames: 16 bytes, as a satellite receiver or a transmitter
module speaks them (115200 8N1 on the wire; carried one frame per UDP datagram here).

    byte 0     fades (lost-frame counter) or RSSI
    byte 1     system: 0x01 DSM2 1024/22 ms, 0x12 DSM2 2048/11 ms, 0xA2 DSMX 2048/22 ms,
               0xB2 DSMX 2048/11 ms
    bytes 2-15 seven big-endian 16-bit words, 0xFFFF = empty slot
        10-bit (1024): bits 15-10 channel id, bits 9-0 value
        11-bit (2048): bit 15 phase (second frame of a pair), bits 14-11 channel id,
                       bits 10-0 value

More than seven channels take two frames (the 11-bit phase bit tells them apart). Spektrum's
channel order is throttle, aileron, elevator, rudder, gear, aux1, aux2, ...

Value <-> microseconds depends on the firmware that decodes the frames; FIRMWARE_MAPPINGS
holds the ones we emulate (docs/ARCHITECTURE.md says which is the default and why).
"""

from __future__ import annotations

import enum
from collections.abc import Mapping
from dataclasses import dataclass

FRAME_BYTES = 16
SLOTS_PER_FRAME = 7
EMPTY_SLOT = 0xFFFF


class DsmFrameError(ValueError):
    """A byte string that is not a valid DSM frame."""


class DsmFormat(enum.Enum):
    """(system byte, resolution bits, frame period in ms)."""

    DSM2_1024_22MS = (0x01, 10, 22)
    DSM2_2048_11MS = (0x12, 11, 11)
    DSMX_2048_22MS = (0xA2, 11, 22)
    DSMX_2048_11MS = (0xB2, 11, 11)

    @property
    def system(self) -> int:
        return self.value[0]

    @property
    def bits(self) -> int:
        return self.value[1]

    @property
    def period_ms(self) -> int:
        return self.value[2]

    @property
    def max_count(self) -> int:
        return (1 << self.bits) - 1

    @classmethod
    def from_system(cls, system: int) -> DsmFormat | None:
        for fmt in cls:
            if fmt.system == system:
                return fmt
        return None


@dataclass(frozen=True)
class DsmFrame:
    """One decoded frame: channel number -> raw count."""

    fades: int
    system: int
    channels: dict[int, int]
    phase: bool


def encode_frames(counts: Mapping[int, int], fmt: DsmFormat, fades: int = 0) -> list[bytes]:
    """Channel counts -> one frame (<= 7 channels) or a pair of frames (8-14 channels)."""
    items = sorted(counts.items())
    max_channels = 16 if fmt.bits == 10 else 12
    if not items:
        raise DsmFrameError("no channels to encode")
    for channel, count in items:
        if not 0 <= channel < max_channels:
            raise DsmFrameError(f"channel {channel} out of range for {fmt.name}")
        if not 0 <= count <= fmt.max_count:
            raise DsmFrameError(f"count {count} out of range 0..{fmt.max_count}")
    if len(items) > 2 * SLOTS_PER_FRAME:
        raise DsmFrameError(f"{len(items)} channels do not fit in two frames")
    groups = [items[:SLOTS_PER_FRAME]]
    if len(items) > SLOTS_PER_FRAME:
        groups.append(items[SLOTS_PER_FRAME:])
    frames = []
    for phase, group in enumerate(groups):
        words = []
        for channel, count in group:
            if fmt.bits == 10:
                words.append((channel << 10) | count)
            else:
                words.append((phase << 15) | (channel << 11) | count)
        words += [EMPTY_SLOT] * (SLOTS_PER_FRAME - len(words))
        frame = bytes([fades & 0xFF, fmt.system]) + b"".join(w.to_bytes(2, "big") for w in words)
        frames.append(frame)
    return frames


def decode_frame(frame: bytes, bits: int) -> DsmFrame:
    """Decode one 16-byte frame with the given resolution (10 or 11 bits).

    In 11-bit mode, id 12 is Spektrum's X-Plus slot: channel 12 + bits 10-9 (+4 with the
    phase bit), value = bits 8-0 times 4.
    """
    if len(frame) != FRAME_BYTES:
        raise DsmFrameError(f"a DSM frame is {FRAME_BYTES} bytes, got {len(frame)}")
    if bits not in (10, 11):
        raise DsmFrameError(f"resolution must be 10 or 11 bits, got {bits}")
    channels: dict[int, int] = {}
    phase = False
    for slot in range(SLOTS_PER_FRAME):
        word = int.from_bytes(frame[2 + 2 * slot: 4 + 2 * slot], "big")
        if word == EMPTY_SLOT:
            continue
        if bits == 10:
            channel, value = (word >> 10) & 0x3F, word & 0x3FF
        else:
            phase = bool(word & 0x8000)
            channel, value = (word >> 11) & 0x0F, word & 0x7FF
            if channel == 12:
                channel = 12 + ((value >> 9) & 0x03) + (4 if phase else 0)
                value = (value & 0x1FF) << 2
        if channel in channels:
            raise DsmFrameError(f"channel {channel} appears twice in one frame")
        channels[channel] = value
    return DsmFrame(frame[0], frame[1], channels, phase)


@dataclass(frozen=True)
class FirmwareMapping:
    """How a receiving firmware turns a raw count into microseconds (11-bit counts)."""

    name: str
    scale_us_per_count: float
    offset_us: float
    rounding: bool = True

    def to_us(self, count: int, bits: int = 11) -> float:
        count11 = count * 2 if bits == 10 else count
        us = count11 * self.scale_us_per_count
        return (round(us) if self.rounding else us) + self.offset_us

    def to_count(self, us: float, bits: int = 11) -> int:
        """The count whose decoded value is nearest `us` (clamped to the valid range)."""
        count11 = (us - self.offset_us) / self.scale_us_per_count
        count = round(count11 / 2) if bits == 10 else round(count11)
        return max(0, min((1 << bits) - 1, int(count)))


#: PX4 (src/lib/rc/dsm.cpp): us = round(v * 0.583) + 903 on 11-bit counts (10-bit counts are
#: doubled first, i.e. 1.166 us per count).
PX4 = FirmwareMapping("px4", 0.583, 903.0)
#: ArduPilot (AP_RCProtocol_DSM): us = (v - 1024) * 1000 / 1700 + 1500 on 11-bit counts.
ARDUPILOT = FirmwareMapping("ardupilot", 1000.0 / 1700.0, 1500.0 - 1024 * 1000.0 / 1700.0,
                            rounding=False)
#: Betaflight (rx/spektrum.c): us = 988 + v / 2 on 11-bit counts (988 + v on 10-bit).
BETAFLIGHT = FirmwareMapping("betaflight", 0.5, 988.0, rounding=False)

FIRMWARE_MAPPINGS: dict[str, FirmwareMapping] = {m.name: m for m in (PX4, ARDUPILOT, BETAFLIGHT)}
