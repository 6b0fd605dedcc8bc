"""A DSM byte stream with arrival times -> channel values, as PX4 decodes it, and captures.

`DsmStreamDecoder` behaves like PX4's `src/lib/rc/dsm.cpp` (gap sync, 10/11-bit guessing,
X-Plus, drops). No installed library decodes DSM, so it is written here from PX4's documented
behaviour. `read_capture` / `decode_capture` run logic-analyser captures of a real receiver
through it; `serial_schedule` turns frames into bytes with their wire times. The frame
format itself is `protocols.dsm`.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from uav_corridor.protocols.dsm import (
    BYTE_TIME_S,
    FRAME_BYTES,
    SLOTS_PER_FRAME,
    DsmFrameError,
    us_table,
)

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
        return channel, int(us_table("px4", 10)[raw & 0x3FF])
    phase = (raw >> 15) & 1
    channel = (raw >> 11) & 0x0F
    if channel < 12:
        return channel, int(us_table("px4", 11)[raw & 0x7FF])
    if channel == 12:  # X-Plus
        channel += ((raw >> 9) & 0x03) + (4 if phase else 0)
        if channel >= MAX_CHANNELS:
            return None
        return channel, int(us_table("px4", 11)[(raw & 0x1FF) << 2])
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
