"""rosbag2's message and file compression: frames told apart from CDR by their magic."""

from __future__ import annotations

from pathlib import Path

import lz4.frame
import pytest
import zstandard
from hypothesis import given
from hypothesis import strategies as st

from uav_corridor.bag.compression import (
    DECOMPRESSION_ERRORS,
    FileDecompressor,
    decompress_message,
    file_kind,
    message_compression,
)
from uav_corridor.bag.errors import BagFormatError

CDR = b"\x00\x01\x00\x00" + bytes(range(40))


@pytest.mark.parametrize(("data", "kind"), [
    (CDR, ""), (zstandard.ZstdCompressor().compress(CDR), "zstd"),
    (lz4.frame.compress(CDR), "lz4"), (b"", ""), (b"\x00", "")])
def test_message_compression_by_magic(data: bytes, kind: str) -> None:
    assert message_compression(data) == kind
    assert decompress_message(data) == (data if not kind else CDR)


@given(st.binary(max_size=64))
def test_cdr_is_never_taken_for_a_frame(tail: bytes) -> None:
    """CDR starts with a 0x00 encapsulation byte; both frame magics start otherwise."""
    assert message_compression(b"\x00" + tail) == ""


def test_zstd_frame_without_content_size_decompresses() -> None:
    stream = zstandard.ZstdCompressor().compressobj()
    frame = stream.compress(CDR) + stream.flush()
    assert decompress_message(frame) == CDR


def test_damaged_frame_raises_a_known_error() -> None:
    with pytest.raises(DECOMPRESSION_ERRORS):
        decompress_message(zstandard.ZstdCompressor().compress(CDR)[:6] + b"\xff" * 8)


def test_file_kinds_and_decompression(tmp_path: Path) -> None:
    mcap = tmp_path / "a.mcap"
    mcap.write_bytes(b"\x89MCAP0\r\n" + b"\x00" * 8)
    packed = tmp_path / "a.mcap.zstd"
    packed.write_bytes(zstandard.ZstdCompressor().compress(mcap.read_bytes()))
    (tmp_path / "b.db3").write_bytes(b"SQLite format 3\x00" + b"\x00" * 8)
    (tmp_path / "c.txt").write_bytes(b"hello")
    assert [file_kind(tmp_path / n) for n in ("a.mcap", "a.mcap.zstd", "b.db3", "c.txt")] == [
        "mcap", "zstd", "sqlite3", ""]
    decompressor = FileDecompressor()
    out = decompressor.decompress(packed)
    assert out.name == "a.mcap" and out.read_bytes() == mcap.read_bytes()
    decompressor.cleanup()
    assert not out.exists()
    bad = tmp_path / "bad.mcap.zstd"
    bad.write_bytes(b"\x28\xb5\x2f\xfd" + b"\xff" * 30)
    with pytest.raises(BagFormatError, match="file-compressed rosbag2 storage file"):
        FileDecompressor().decompress(bad)
