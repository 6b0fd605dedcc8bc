"""`bag info` text: the layout of `ros2 bag info`, plus compression and per-topic rates."""

from __future__ import annotations

from datetime import UTC, datetime

from uav_corridor.bag.gaps import RecordingHealth
from uav_corridor.bag.records import BagSummary

_LABEL = 19


def human_size(size_bytes: int) -> str:
    """1536 -> "1.5 KiB" (binary units, like ros2 bag info)."""
    value = float(size_bytes)
    for unit in ("B", "KiB", "MiB", "GiB"):
        if value < 1024 or unit == "GiB":
            return f"{value:.0f} B" if unit == "B" else f"{value:.1f} {unit}"
        value /= 1024
    return f"{value:.1f} GiB"


def format_time(t_ns: int) -> str:
    """"Jan 02 2024 10:00:00.123456789 (1704189600.123456789)" in UTC."""
    sec, nsec = divmod(t_ns, 1_000_000_000)
    date = datetime.fromtimestamp(sec, tz=UTC).strftime("%b %d %Y %H:%M:%S")
    return f"{date}.{nsec:09d} ({sec}.{nsec:09d})"


def compression_text(summary: BagSummary) -> str:
    """"zstd (12 chunks)"; rosbag2's message/file compression first when the bag has it:
    "zstd per message; chunks none (3 chunks)", "zstd per file; chunks ..."."""
    chunks = (f"{', '.join(summary.compression) or 'none'} ({summary.chunk_count} chunks)"
              if summary.chunk_count or summary.storage_id == "mcap" else "")
    if summary.compression_mode in ("message", "file"):
        own = f"{summary.compression_format or 'zstd'} per {summary.compression_mode}"
        return f"{own}; chunks {chunks}" if chunks else own
    return chunks or "none"


def format_summary(summary: BagSummary) -> str:
    """The multi-line `bag info` report of a summary."""
    def line(label: str, value: str) -> str:
        return f"{label + ':':<{_LABEL}}{value}"

    files = [str(f.name) for f in summary.files]
    lines = [line("Files", files[0] if files else "")]
    lines += [" " * _LABEL + name for name in files[1:]]
    duration_s = summary.duration_ns * 1e-9
    lines += [
        line("Bag size", human_size(summary.size_bytes)),
        line("Storage id", summary.storage_id or "mcap"),
        line("ROS Distro", summary.ros_distro or "unknown"),
        line("Duration", f"{duration_s:.9f}s"),
        line("Start", format_time(summary.start_ns) if summary.message_count else "-"),
        line("End", format_time(summary.end_ns) if summary.message_count else "-"),
        line("Messages", str(summary.message_count)),
        line("Compression", compression_text(summary)),
    ]
    width = max((len(t.name) for t in summary.topics), default=0)
    type_width = max((len(t.type_name) for t in summary.topics), default=0)
    for i, topic in enumerate(summary.topics):
        text = (f"Topic: {topic.name:<{width}} | Type: {topic.type_name:<{type_width}} | "
                f"Count: {topic.message_count} | Rate: {topic.rate_hz:.2f} Hz | "
                f"Serialization Format: {topic.serialization_format}")
        lines.append(line("Topic information", text) if i == 0 else " " * _LABEL + text)
    if not summary.topics:
        lines.append(line("Topic information", ""))
    health = RecordingHealth.from_custom_data(summary.custom_data)
    if health is not None:
        lines.append(line("Recording", health.summary_line()))
        lines += [" " * _LABEL + text for text in health.topic_lines()]
    if summary.problems:
        lines.append(line("Problems", summary.problems[0]))
        lines += [" " * _LABEL + p for p in summary.problems[1:]]
    return "\n".join(lines)
