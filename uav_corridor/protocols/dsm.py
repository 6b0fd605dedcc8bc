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

Two layers live here:
- `encode_frames` / `decode_frame`: one frame <-> channel counts (the wire format).
- `FirmwareMapping`: raw count -> microseconds as each receiving firmware computes it.
The byte-stream decoder (PX4's behaviour, logic-analyser captures) is `protocols.dsm_stream`.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

FRAME_BYTES = 16
SLOTS_PER_FRAME = 7
EMPTY_SLOT = 0xFFFF
#: DSM serial line: 115200 baud, 8N1 = 10 bits per byte.
BAUD_RATE = 115200
BYTE_TIME_S = 10.0 / BAUD_RATE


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
    def period_s(self) -> float:
        return self.value[2] * 1e-3

    @property
    def max_count(self) -> int:
        return (1 << self.bits) - 1

    @property
    def max_channels(self) -> int:
        """Plain channel ids the format can carry (11-bit ids 12+ are X-Plus)."""
        return 16 if self.bits == 10 else 12

    @classmethod
    def from_system(cls, system: int) -> DsmFormat | None:
        for fmt in cls:
            if fmt.system == system:
                return fmt
        return None

    @classmethod
    def from_name(cls, name: str) -> DsmFormat:
        """'dsm2_1024_22ms', 'DSM2_2048_11MS', ... (case-insensitive)."""
        try:
            return cls[name.upper()]
        except KeyError:
            known = ", ".join(f.name.lower() for f in cls)
            raise DsmFrameError(f"unknown DSM format '{name}' (known: {known})") from None


@dataclass(frozen=True)
class DsmFrame:
    """One decoded frame: channel number -> raw count."""

    fades: int
    system: int
    channels: dict[int, int]
    phase: bool


def _check_counts(items: Sequence[tuple[int, int]], fmt: DsmFormat) -> None:
    if not items:
        raise DsmFrameError("no channels to encode")
    for channel, count in items:
        if not 0 <= channel < fmt.max_channels:
            raise DsmFrameError(f"channel {channel} out of range for {fmt.name}")
        if not 0 <= count <= fmt.max_count:
            raise DsmFrameError(f"count {count} out of range 0..{fmt.max_count}")


def _frame_bytes(group: Sequence[tuple[int, int]], fmt: DsmFormat, phase: int,
                 fades: int) -> bytes:
    words = []
    for channel, count in group:
        if fmt.bits == 10:
            words.append((channel << 10) | count)
        else:
            words.append((phase << 15) | (channel << 11) | count)
    words += [EMPTY_SLOT] * (SLOTS_PER_FRAME - len(words))
    return bytes([fades & 0xFF, fmt.system]) + b"".join(w.to_bytes(2, "big") for w in words)


def encode_frames(counts: Mapping[int, int], fmt: DsmFormat, fades: int = 0,
                  fill: bool = False) -> list[bytes]:
    """Channel counts -> one frame (<= 7 channels) or a pair of frames (8-14 channels).

    Empty slots are 0xFFFF unless `fill` is set: then the second frame of a pair repeats
    channels of the first one in its free slots, as Spektrum transmitters do (PX4 counts a
    0xFFFF slot in a 10-bit frame as a bad frame, so a full frame is the safe choice).
    """
    items = sorted(counts.items())
    _check_counts(items, fmt)
    if len(items) > 2 * SLOTS_PER_FRAME:
        raise DsmFrameError(f"{len(items)} channels do not fit in two frames")
    groups = [items[:SLOTS_PER_FRAME]]
    if len(items) > SLOTS_PER_FRAME:
        second = items[SLOTS_PER_FRAME:]
        if fill:
            second += items[:SLOTS_PER_FRAME - len(second)]
        groups.append(second)
    return [_frame_bytes(group, fmt, phase, fades) for phase, group in enumerate(groups)]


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


# --- count <-> microseconds, per receiving firmware ------------------------------------------

def _roundf(x: np.ndarray) -> np.ndarray:
    """C roundf: half away from zero (numpy's round is half to even)."""
    return np.sign(x) * np.floor(np.abs(x) + np.float32(0.5))


def _px4_us(counts: np.ndarray, bits: int) -> np.ndarray:
    # PX4 src/lib/rc/dsm.cpp (main line since 2021): roundf(v * 0.583f) + 903 for 11-bit,
    # roundf(v * 1.166f) + 903 for 10-bit, in float32.
    scale = np.float32(0.583) if bits == 11 else np.float32(1.166)
    return _roundf(counts.astype(np.float32) * scale).astype(np.int64) + 903


def _ardupilot_us(counts: np.ndarray, bits: int) -> np.ndarray:
    # ArduPilot AP_RCProtocol_DSM: 10-bit counts doubled, then
    # ((v - 1024) * 1000) / 1700 + 1500 in C integer arithmetic (truncation toward zero).
    v = counts.astype(np.int64) * (2 if bits == 10 else 1)
    num = (v - 1024) * 1000
    return np.sign(num) * (np.abs(num) // 1700) + 1500


def _betaflight_us(counts: np.ndarray, bits: int) -> np.ndarray:
    # Betaflight rx/spektrum.c spektrumReadRawRC: 988 + (v >> 1) in 2048 mode, 988 + v in 1024.
    v = counts.astype(np.int64)
    return 988 + (v >> 1 if bits == 11 else v)


_FORMULAS = {"px4": _px4_us, "ardupilot": _ardupilot_us, "betaflight": _betaflight_us}


@dataclass(frozen=True)
class FirmwareMapping:
    """How a receiving firmware turns a raw count into integer microseconds.

    `to_us` is the firmware's own integer formula; `to_count` is its inverse: the count whose
    decoded value is nearest the requested pulse width (ties to the lower count).
    """

    name: str
    description: str

    def __post_init__(self) -> None:
        if self.name not in _FORMULAS:
            raise ValueError(f"no count->us formula for firmware '{self.name}'")

    def to_us(self, count: int, bits: int = 11) -> int:
        _check_bits(bits)
        return int(self._table(bits)[int(count)])

    def to_count(self, us: float, bits: int = 11) -> int:
        _check_bits(bits)
        if not math.isfinite(us):
            raise ValueError(f"pulse width {us} is not finite")
        table = self._table(bits)
        i = int(np.searchsorted(table, us))
        if i <= 0:
            return 0
        if i >= len(table):
            return len(table) - 1
        return i - 1 if us - table[i - 1] <= table[i] - us else i

    def us_range(self, bits: int = 11) -> tuple[int, int]:
        table = self._table(bits)
        return int(table[0]), int(table[-1])

    def _table(self, bits: int) -> np.ndarray:
        return us_table(self.name, bits)


def _check_bits(bits: int) -> None:
    if bits not in (10, 11):
        raise DsmFrameError(f"resolution must be 10 or 11 bits, got {bits}")


_TABLES: dict[tuple[str, int], np.ndarray] = {}


def us_table(name: str, bits: int) -> np.ndarray:
    """Firmware `name`'s microseconds for every raw count of a `bits`-bit channel."""
    key = (name, bits)
    if key not in _TABLES:
        _TABLES[key] = _FORMULAS[name](np.arange(1 << bits), bits)
    return _TABLES[key]


PX4 = FirmwareMapping("px4", "PX4 dsm.cpp: roundf(v*0.583)+903 (11-bit), roundf(v*1.166)+903")
ARDUPILOT = FirmwareMapping("ardupilot", "ArduPilot: (v11-1024)*1000/1700+1500, integer")
BETAFLIGHT = FirmwareMapping("betaflight", "Betaflight: 988+(v11>>1), 988+v10")

FIRMWARE_MAPPINGS: dict[str, FirmwareMapping] = {m.name: m for m in (PX4, ARDUPILOT, BETAFLIGHT)}
