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

Three layers live here:
- `encode_frames` / `decode_frame`: one frame <-> channel counts (the wire format).
- `DsmStreamDecoder`: a byte stream with arrival times -> channel values in microseconds, the
  way PX4's `src/lib/rc/dsm.cpp` does it (gap sync, 10/11-bit guessing, X-Plus, drops). No
  installed library decodes DSM, so it is written here from PX4's documented behaviour.
- `FirmwareMapping`: raw count -> microseconds as each receiving firmware computes it.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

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
        return _us_table(self.name, bits)


def _check_bits(bits: int) -> None:
    if bits not in (10, 11):
        raise DsmFrameError(f"resolution must be 10 or 11 bits, got {bits}")


_TABLES: dict[tuple[str, int], np.ndarray] = {}


def _us_table(name: str, bits: int) -> np.ndarray:
    key = (name, bits)
    if key not in _TABLES:
        _TABLES[key] = _FORMULAS[name](np.arange(1 << bits), bits)
    return _TABLES[key]


PX4 = FirmwareMapping("px4", "PX4 dsm.cpp: roundf(v*0.583)+903 (11-bit), roundf(v*1.166)+903")
ARDUPILOT = FirmwareMapping("ardupilot", "ArduPilot: (v11-1024)*1000/1700+1500, integer")
BETAFLIGHT = FirmwareMapping("betaflight", "Betaflight: 988+(v11>>1), 988+v10")

FIRMWARE_MAPPINGS: dict[str, FirmwareMapping] = {m.name: m for m in (PX4, ARDUPILOT, BETAFLIGHT)}


# --- PX4-style byte-stream decoder -----------------------------------------------------------

#: PX4's DSM_MAX_CHANNEL_COUNT.
MAX_CHANNELS = 18
_UNUSED = -1  # 11-bit blank slot (id 15 with the phase bit)
_GAP_US = 5000.0  # a byte this long after the previous one starts a frame
_LOST_SIGNAL_US = 1_000_000.0  # no good frame for this long: guess the format again
_CHANNEL_STALE_US = 50_000.0  # a channel not refreshed for this long holds the output back
_GUESS_FRAMES = 15
_GUESS_BAD_ALLOWED = 5
_GUESS_MIN_CHANNELS = 5
_GUESS_MIN_SEEN = 4


def px4_channel_word(raw: int, bits: int) -> tuple[int, int] | None:
    """One 16-bit slot -> (channel, microseconds) as PX4 decodes it, (_UNUSED, 0) for a
    blank 11-bit slot, None for a slot PX4 rejects."""
    if bits == 10:
        channel = (raw >> 10) & 0x3F
        if channel >= MAX_CHANNELS:
            return None
        return channel, int(_us_table("px4", 10)[raw & 0x3FF])
    phase = (raw >> 15) & 1
    channel = (raw >> 11) & 0x0F
    if channel < 12:
        return channel, int(_us_table("px4", 11)[raw & 0x7FF])
    if channel == 12:  # X-Plus
        channel += ((raw >> 9) & 0x03) + (4 if phase else 0)
        if channel >= MAX_CHANNELS:
            return None
        return channel, int(_us_table("px4", 11)[(raw & 0x1FF) << 2])
    if channel == 0x0F and phase:
        return _UNUSED, 0
    return None


def _contiguous_count(mask: int) -> tuple[int, bool]:
    """(channels 0..n-1 all present -> n, gap after them?) over MAX_CHANNELS bits.

    As in PX4, a mask with all MAX_CHANNELS bits set yields a count of 0.
    """
    count, end, gap = 0, False, False
    for i in range(MAX_CHANNELS):
        if mask & (1 << i):
            if end:
                gap = True
                break
        else:
            if not end:
                count = i
            end = True
    return count, gap


class _FormatGuess:
    """PX4's 10/11-bit sniffer: 15 frames decoded both ways, then a vote."""

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self.masks = {10: 0, 11: 0}
        self.good = {10: 0, 11: 0}
        self.seen = {10: [0] * MAX_CHANNELS, 11: [0] * MAX_CHANNELS}
        self.samples = 0

    def add(self, frame: bytes) -> tuple[int, int] | None:
        """Feed one frame; (bits, channel count) once the format is known, else None."""
        found: dict[int, set[int]] = {10: set(), 11: set()}
        valid = {10: True, 11: True}
        for slot in range(SLOTS_PER_FRAME):
            raw = (frame[2 + 2 * slot] << 8) | frame[3 + 2 * slot]
            for bits in (10, 11):
                decoded = px4_channel_word(raw, bits)
                if decoded is None:
                    continue
                channel = decoded[0]
                if channel == _UNUSED:
                    break  # PX4 skips the rest of this slot (its `continue`)
                if channel in found[bits]:
                    valid[bits] = False
                else:
                    self.seen[bits][channel] += 1
                    found[bits].add(channel)
        for bits in (10, 11):
            if valid[bits]:
                self.good[bits] += 1
                for channel in found[bits]:
                    self.masks[bits] |= 1 << channel
        self.samples += 1
        if self.samples < _GUESS_FRAMES:
            return None
        for bits in (11, 10):  # 11-bit wins when both pass
            count, gap = _contiguous_count(self.masks[bits])
            seen_ok = count > 0 and not gap and all(
                self.seen[bits][i] >= _GUESS_MIN_SEEN for i in range(min(count, 12)))
            if (self.good[bits] > self.samples - _GUESS_BAD_ALLOWED and not gap
                    and count >= _GUESS_MIN_CHANNELS and seen_ok):
                return bits, count
        self.reset()
        return None


@dataclass(frozen=True)
class DsmResult:
    """Channel values decoded from the stream, in PX4's output order (microseconds).

    PX4 moves Spektrum channels 0, 1, 2 (throttle, aileron, elevator) to slots 2, 0, 1;
    `spektrum_us` undoes that (index = Spektrum channel number).
    """

    time_us: float
    values_us: tuple[int, ...]
    bits: int
    drops: int
    fades_or_rssi: int

    @property
    def spektrum_us(self) -> tuple[int, ...]:
        return px4_to_spektrum_order(self.values_us)


def px4_to_spektrum_order(values: Sequence[int]) -> tuple[int, ...]:
    """PX4 output order (aileron, elevator, throttle, ...) -> Spektrum channel order."""
    out = list(values)
    if len(out) >= 3:
        out[0], out[1], out[2] = values[2], values[0], values[1]
    return tuple(out)


class DsmStreamDecoder:
    """A DSM byte stream -> channel values, behaving like PX4's dsm_parse/dsm_decode.

    Feed bytes with their arrival times (microseconds, any monotonic origin). While out of
    sync a byte starts a frame only after a gap > 5 ms; in sync exactly 16 bytes are taken
    and decoded. Until the format is known, frames go to the 10/11-bit guesser; a frame that
    fails to decode after that is counted in `drops` and puts the decoder out of sync. A
    result is returned once every channel has a value refreshed within 50 ms.
    """

    def __init__(self, max_channels: int = MAX_CHANNELS) -> None:
        self.max_channels = min(max_channels, MAX_CHANNELS)
        self.drops = 0
        self.bits = 0
        self.channel_count = 0
        self.frames_decoded = 0
        self._guess = _FormatGuess()
        self._synced = False
        self._buf = bytearray()
        self._last_rx_us = 0.0
        self._last_frame_us = 0.0
        self._values = [0] * MAX_CHANNELS
        self._seen_us = [0.0] * MAX_CHANNELS
        self._fades = 0

    def feed(self, byte: int, time_us: float) -> DsmResult | None:
        """One byte at `time_us`; a result when this byte completed a usable frame."""
        ok = False
        if self._synced:
            self._buf.append(byte)
            if len(self._buf) == FRAME_BYTES:
                ok = self._decode(bytes(self._buf), time_us)
                self._buf.clear()
                self._synced = ok
        elif time_us - self._last_rx_us > _GAP_US:
            self._synced = True
            self._buf = bytearray([byte])
        result = self._result(time_us) if ok else None
        if not ok or result is not None or not self._stale(time_us):
            self._last_rx_us = time_us
        return result

    def feed_bytes(self, data: bytes, start_us: float,
                   byte_time_us: float = BYTE_TIME_S * 1e6) -> list[DsmResult]:
        """A burst of bytes arriving back to back from `start_us` (one frame, a datagram)."""
        out = []
        for i, b in enumerate(data):
            result = self.feed(b, start_us + i * byte_time_us)
            if result is not None:
                out.append(result)
        return out

    def _stale(self, time_us: float) -> bool:
        return any(time_us - self._seen_us[i] > _CHANNEL_STALE_US
                   for i in range(self.channel_count))

    def _result(self, time_us: float) -> DsmResult | None:
        if self._stale(time_us):
            return None  # PX4 returns before it updates its receive time here
        n = min(self.channel_count, self.max_channels)
        values = tuple(self._values[:n])
        if not all(values):
            return None
        return DsmResult(time_us, values, self.bits, self.drops, self._fades)

    def _decode(self, frame: bytes, time_us: float) -> bool:
        if time_us - self._last_frame_us > _LOST_SIGNAL_US and self.bits:
            self._reset_guess()
        expected = self.channel_count  # PX4 passes the count from before this frame's guess
        if not self.bits:
            guessed = self._guess.add(frame)
            if guessed is None:
                return False
            self.bits, self.channel_count = guessed
        found: set[int] = set()
        for slot in range(SLOTS_PER_FRAME):
            raw = (frame[2 + 2 * slot] << 8) | frame[3 + 2 * slot]
            decoded = px4_channel_word(raw, self.bits)
            if decoded is None:
                self.drops += 1
                return False
            channel, us = decoded
            if channel == _UNUSED:
                continue
            if channel in found or channel >= expected:
                self._reset_guess()
                self.drops += 1
                return False
            found.add(channel)
            out = {0: 2, 1: 0, 2: 1}.get(channel, channel)
            self._values[out] = us
            self._seen_us[out] = time_us
        self._fades = frame[0]
        self._last_frame_us = time_us
        self.frames_decoded += 1
        return True

    def _reset_guess(self) -> None:
        self._guess.reset()
        self.bits = 0


# --- captures --------------------------------------------------------------------------------

@dataclass(frozen=True)
class CapturedByte:
    time_s: float
    value: int


def read_capture(path: str | Path, skip_lines: int = 0) -> list[CapturedByte]:
    """A logic-analyser CSV (`Time [s],Value,Parity Error,Framing Error`, hex or decimal
    values) -> bytes with times. `skip_lines` drops that many lines first (header included),
    the way PX4's RC test trashes the first 20."""
    out = []
    lines = Path(path).read_text().splitlines()
    for number, line in enumerate(lines[skip_lines:], start=skip_lines + 1):
        fields = line.split(",")
        if len(fields) < 2 or not fields[0].strip() or fields[0].startswith("Time"):
            continue
        try:
            value = int(fields[1], 0)
            time_s = float(fields[0])
        except ValueError:
            raise DsmFrameError(f"{path}:{number}: not 'time,value': {line!r}") from None
        if not 0 <= value <= 0xFF:
            raise DsmFrameError(f"{path}:{number}: byte value {value} out of range")
        out.append(CapturedByte(time_s, value))
    return out


def px4_time_us(time_s: float) -> float:
    """Seconds -> microseconds the way PX4's test computes it (float32 `f * 1e6f`,
    truncated to an integer timestamp)."""
    return float(int(np.float32(time_s) * np.float32(1e6)))


def decode_capture(data: Iterable[CapturedByte],
                   max_channels: int = MAX_CHANNELS) -> tuple[DsmStreamDecoder, list[DsmResult]]:
    """Run a capture through a fresh `DsmStreamDecoder`; (decoder, results)."""
    decoder = DsmStreamDecoder(max_channels)
    results = []
    for item in data:
        result = decoder.feed(item.value, px4_time_us(item.time_s))
        if result is not None:
            results.append(result)
    return decoder, results


def serial_schedule(frames: Iterable[bytes], period_s: float,
                    start_s: float = 0.0) -> Iterator[CapturedByte]:
    """Frames sent one per `period_s` at 115200 8N1 -> bytes with their wire times."""
    for k, frame in enumerate(frames):
        t0 = start_s + k * period_s
        for i, b in enumerate(frame):
            yield CapturedByte(t0 + i * BYTE_TIME_S, b)
