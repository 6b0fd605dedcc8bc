"""Counters, rate and latency windows that nodes keep and report on /diagnostics.

Pure Python: the ROS layer turns a `HealthReport` into a diagnostic_msgs/DiagnosticStatus.
"""

from __future__ import annotations

import collections
import enum
from dataclasses import dataclass, field

import numpy as np


class Level(enum.IntEnum):
    """Same values as diagnostic_msgs/DiagnosticStatus levels."""

    OK = 0
    WARN = 1
    ERROR = 2
    STALE = 3


class RateMeter:
    """Event rate over a sliding window of event times (seconds, any monotonic clock)."""

    def __init__(self, window_s: float = 2.0, max_events: int = 4096) -> None:
        self.window_s = window_s
        self._times: collections.deque[float] = collections.deque(maxlen=max_events)

    def tick(self, t_s: float) -> None:
        if self._times and t_s < self._times[-1]:  # clock went backwards (bag loop, reset)
            self._times.clear()
        self._times.append(t_s)

    def rate_hz(self, now_s: float) -> float:
        while self._times and self._times[0] < now_s - self.window_s:
            self._times.popleft()
        if len(self._times) < 2:
            return 0.0
        span = self._times[-1] - self._times[0]
        return (len(self._times) - 1) / span if span > 0 else 0.0

    def last_s(self) -> float | None:
        return self._times[-1] if self._times else None


class Window:
    """The last N samples of a quantity (latency, compute time, jitter) with percentiles."""

    def __init__(self, size: int = 1000) -> None:
        self._values: collections.deque[float] = collections.deque(maxlen=size)

    def add(self, value: float) -> None:
        self._values.append(value)

    def __len__(self) -> int:
        return len(self._values)

    def percentile(self, q: float) -> float:
        if not self._values:
            return float("nan")
        return float(np.percentile(np.fromiter(self._values, float), q))


def counter_key(counter: str) -> str:
    """The key under which a counter appears in a report ("failed" -> "failed count")."""
    return f"{counter} count"


@dataclass(frozen=True)
class HealthReport:
    """One status: a level, a short message and key/value figures."""

    name: str
    level: Level
    message: str
    values: dict[str, str]


@dataclass
class Health:
    """What a node keeps about itself: named counters, rates and sample windows."""

    name: str
    counters: collections.Counter = field(default_factory=collections.Counter)
    rates: dict[str, RateMeter] = field(default_factory=dict)
    windows: dict[str, Window] = field(default_factory=dict)

    def count(self, key: str, n: int = 1) -> None:
        self.counters[key] += n

    def tick(self, key: str, t_s: float) -> None:
        self.rates.setdefault(key, RateMeter()).tick(t_s)

    def sample(self, key: str, value: float) -> None:
        self.windows.setdefault(key, Window()).add(value)

    def report(self, now_s: float, level: Level = Level.OK, message: str = "ok",
               extra: dict[str, str] | None = None) -> HealthReport:
        values = {counter_key(key): str(n) for key, n in sorted(self.counters.items())}
        for key, meter in sorted(self.rates.items()):
            values[f"{key} rate (Hz)"] = f"{meter.rate_hz(now_s):.2f}"
        for key, window in sorted(self.windows.items()):
            values[f"{key} p50"] = f"{window.percentile(50):.4g}"
            values[f"{key} p99"] = f"{window.percentile(99):.4g}"
        values.update(extra or {})
        return HealthReport(self.name, level, message, values)
