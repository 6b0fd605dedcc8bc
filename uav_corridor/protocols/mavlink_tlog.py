"""Recorded MAVLink telemetry: .tlog files (QGroundControl / MAVProxy) as link bytes."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path


def tlog_records(path: str | Path) -> Iterator[tuple[float, bytes]]:
    """A .tlog (8-byte big-endian µs timestamp + one raw packet, repeated) -> (time_s, bytes).

    The packet length is read from its header (MAVLink 1: byte 1 + 8, MAVLink 2: byte 1 +
    12, +25 with a signature). Where a record does not start with a MAVLink magic byte, the
    bytes up to the next plausible record (magic byte after a timestamp within an hour of the
    last one) come out as one chunk, for the parser to report as corrupted data.
    """
    data = Path(path).read_bytes()
    i, last_us = 0, None
    while i + 9 < len(data):
        stamp_us = int.from_bytes(data[i:i + 8], "big")
        if _record_at(data, i, last_us):
            start = i + 8
            if data[start] == 0xFE:
                end = start + data[start + 1] + 8
            else:
                end = start + data[start + 1] + 12 + (13 if data[start + 2] & 0x01 else 0)
            yield stamp_us * 1e-6, data[start:end]
            i, last_us = end, stamp_us
            continue
        j = i + 1
        while j + 9 < len(data) and not _record_at(data, j, last_us):
            j += 1
        if j + 9 >= len(data):
            j = len(data)
        yield (last_us or 0) * 1e-6, data[i:j]
        i = j


def _record_at(data: bytes, i: int, last_us: int | None) -> bool:
    if data[i + 8] not in (0xFE, 0xFD):
        return False
    if last_us is None:
        return True
    stamp_us = int.from_bytes(data[i:i + 8], "big")
    return last_us - 1_000_000 <= stamp_us <= last_us + 3_600_000_000


def replay_bytes(path: str | Path, chunk_bytes: int = 1024) -> Iterator[bytes]:
    """The link bytes of a .tlog (timestamps removed), cut into chunks of about `chunk_bytes`:
    what a UDP stream of the same traffic carries."""
    chunk = bytearray()
    for _, packet in tlog_records(path):
        chunk += packet
        if len(chunk) >= chunk_bytes:
            yield bytes(chunk)
            chunk.clear()
    if chunk:
        yield bytes(chunk)
