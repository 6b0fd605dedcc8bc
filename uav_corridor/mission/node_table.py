"""The report's "Nodes" section: each node's last /diagnostics as rows of (figure, value,
unit), numbers rounded to what they can mean (no `3.553e-12`).

A key's unit comes from its name: `latency_ms p50` -> "latency p50" in ms, `rate (Hz)` ->
Hz, `... count` -> a count; other values are shown as text. Numbers keep four significant
digits; anything below 1e-6 of its unit is shown as 0; counts are integers.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping

#: name suffixes that carry a unit: (regex on the key, unit, how the key is shown)
_UNITS = (
    (re.compile(r"^(.*?)_ms(\b.*)$"), "ms"),
    (re.compile(r"^(.*?)_s(\b.*)$"), "s"),
    (re.compile(r"^(.*?)_m(\b.*)$"), "m"),
    (re.compile(r"^(.*?)_hz(\b.*)$", re.IGNORECASE), "Hz"),
)
_PARENS = re.compile(r"^(.*?)\s*\(([^)]+)\)\s*$")


def format_number(value: float) -> str:
    """Four significant digits, no exponent for everyday magnitudes, 0 for float noise."""
    if not math.isfinite(value):
        return "n/a"
    if abs(value) < 1e-6:
        return "0"
    if value == int(value) and abs(value) < 1e9:
        return str(int(value))
    if 1e-3 <= abs(value) < 1e6:
        digits = max(0, 3 - math.floor(math.log10(abs(value))))
        return f"{value:.{digits}f}".rstrip("0").rstrip(".")
    return f"{value:.3g}"


def figure_row(key: str, value: str) -> tuple[str, str, str]:
    """(figure, value, unit) of one /diagnostics key/value."""
    name, unit = key, ""
    match = _PARENS.match(key)
    if match:
        name, unit = match.group(1), match.group(2)
    else:
        for pattern, u in _UNITS:
            m = pattern.match(key)
            if m:
                name, unit = (m.group(1) + m.group(2)).strip(), u
                break
    if name.endswith(" count"):
        name, unit = name[:-len(" count")], unit or "count"
    try:
        number = float(value)
    except ValueError:
        return name, value, unit
    return name, format_number(number), unit


def node_rows(figures: Mapping[str, Mapping[str, str]]) -> list[tuple[str, str, str, str]]:
    """(node, figure, value, unit) for every node's figures, nodes in name order."""
    rows = []
    for node in sorted(figures):
        for key, value in figures[node].items():
            rows.append((node, *figure_row(key, value)))
    return rows
