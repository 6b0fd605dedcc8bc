"""builtin_interfaces/Time <-> seconds (float) on the graph's clock."""

from __future__ import annotations

from builtin_interfaces.msg import Time


def stamp_to_s(stamp: Time) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def s_to_stamp(t_s: float) -> Time:
    ns = round(t_s * 1e9)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
