"""rosbag2's own compression on top of the storage: per message, or per file.

- **Message mode** (`ros2 bag record --compression-mode message`): each message's CDR bytes
  are one compressed frame (zstd in rosbag2; lz4 frames from other writers are read too).
  A CDR message always starts with a 0x00 byte (its encapsulation kind), so the frame magic
  tells compressed messages apart, with or without the bag's metadata (a file cut before
  its metadata record is still decoded).
- **File mode** (`--compression-mode file`): every storage file is one zstd stream,
  `NAME_0.mcap.zstd` / `NAME_0.db3.zstd`. Such a file is decompressed into a temporary
  directory and read from there (rosbag2 does the same); the copy goes when the reader does.

zstandard and lz4 are the libraries the `mcap` package itself decompresses chunks with.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import lz4.frame
import zstandard

from uav_corridor.bag.errors import BagFormatError

ZSTD_MAGIC = b"\x28\xb5\x2f\xfd"
LZ4_MAGIC = b"\x04\x22\x4d\x18"
MCAP_MAGIC = b"\x89MCAP0\r\n"
SQLITE_MAGIC = b"SQLite format 3\x00"
#: what the decompressors raise on damaged frames
DECOMPRESSION_ERRORS: tuple[type[BaseException], ...] = (
    zstandard.ZstdError, RuntimeError, ValueError, MemoryError)


def message_compression(data: bytes) -> str:
    """"zstd", "lz4" or "" (plain CDR) for one message's stored bytes."""
    head = bytes(data[:4])
    if head == ZSTD_MAGIC:
        return "zstd"
    if head == LZ4_MAGIC:
        return "lz4"
    return ""


def decompress_message(data: bytes) -> bytes:
    """The CDR bytes of a stored message (unchanged when it is not compressed); raises what
    the decompressor raises on a damaged frame (see DECOMPRESSION_ERRORS)."""
    kind = message_compression(data)
    if kind == "zstd":
        # decompressobj: frames without a content size in their header decode too
        return zstandard.ZstdDecompressor().decompressobj().decompress(data)
    if kind == "lz4":
        return bytes(lz4.frame.decompress(data))
    return data


def file_kind(path: Path) -> str:
    """"mcap", "sqlite3", "zstd" (a file-compressed storage file) or "" from the first
    bytes of a file."""
    with path.open("rb") as f:
        head = f.read(16)
    if head.startswith(MCAP_MAGIC):
        return "mcap"
    if head.startswith(SQLITE_MAGIC):
        return "sqlite3"
    if head.startswith(ZSTD_MAGIC):
        return "zstd"
    return ""


class FileDecompressor:
    """Decompresses file-compressed storage files into one temporary directory."""

    def __init__(self) -> None:
        self._dir: tempfile.TemporaryDirectory[str] | None = None

    def decompress(self, path: Path) -> Path:
        """The decompressed copy of `path` (`x.mcap.zstd` -> `<tmp>/x.mcap`); raises
        BagFormatError when the stream is damaged."""
        if self._dir is None:
            self._dir = tempfile.TemporaryDirectory(prefix="uav_corridor_bag_")
        name = path.name[:-len(".zstd")] if path.name.endswith(".zstd") else path.name + ".raw"
        out = Path(self._dir.name) / name
        try:
            with path.open("rb") as src, out.open("wb") as dst:
                zstandard.ZstdDecompressor().copy_stream(src, dst)
        except (OSError, *DECOMPRESSION_ERRORS) as exc:
            raise BagFormatError(
                f"'{path}' is a file-compressed rosbag2 storage file (zstd) that cannot be "
                f"decompressed ({exc}); try `zstd -d {path.name}` and open the result") from None
        return out

    def cleanup(self) -> None:
        if self._dir is not None:
            self._dir.cleanup()
            self._dir = None
