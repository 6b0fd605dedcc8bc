"""R9: gaps in a recording, per topic, against the topic's own measured rate.

A topic's rate is measured over its last `WINDOW` intervals: the rate reported is 1 / their
mean; the period a gap is judged against is their 90th percentile, the longest interval the
topic normally has (a node that ticks on a timer and on events publishes in bursts: the
mean and the median fall to the spacing inside the bursts, and every normal pause between
them would be a "gap").
The times are the messages' header stamps when their type has one (the sender's clock, so
transport jitter on a loaded machine is not taken for a gap), else the log (receive)
times; both are sim time in a `use_sim_time` graph. Once `min_intervals` intervals were
seen, an interval longer than `factor` such periods is a gap: it is counted, the longest kept,
and it stays out of the rate's window; `RATE_CHANGE` gaps in a row mean the topic's rate
changed: the window starts again. Together with the messages the recorder itself
dropped (its writer queue full), this says what a bag is missing. The recorder keeps one
`GapCounter` per topic on its writer thread (what is counted is what reached the bag) and
stores `RecordingHealth` in the bag's metadata (`custom_data["uav_corridor.recording"]`,
JSON), where `bag info` and the flight report read it.
"""

from __future__ import annotations

import json
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass

#: custom_data key of the recording health in the rosbag2 metadata
CUSTOM_DATA_KEY = "uav_corridor.recording"
#: intervals the period is the mean of
WINDOW = 64
#: this many gaps in a row are a new rate, not gaps to count on
RATE_CHANGE = 3
#: the judged period is this percentile of the window's intervals
PERIOD_PERCENTILE = 0.9
#: and is recomputed every this many intervals (a sort of WINDOW values)
_REFRESH = 8


@dataclass(frozen=True)
class TopicGaps:
    """One topic's recording figures."""

    topic: str
    messages: int
    rate_hz: float  # measured: 1 / mean interval of the last WINDOW (0 until enough)
    gaps: int
    longest_gap_s: float
    dropped: int  # by the recorder's own queue


class GapCounter:
    """Gaps in one topic's message times; `add` every written message in order."""

    def __init__(self, factor: float = 3.0, min_intervals: int = 20) -> None:
        self.factor = factor
        self.min_intervals = min_intervals
        self.messages = 0
        self._gaps: list[int] = []  # gap intervals counted [ns]
        self._pending: list[int] = []  # gaps in a row, not yet told from a rate change
        self._intervals: deque[int] = deque(maxlen=WINDOW)
        self._window_sum_ns = 0
        self._seen_intervals = 0
        self._judged_period_ns = 0.0
        self._last_ns: int | None = None

    @property
    def gaps(self) -> int:
        return len(self._gaps) + len(self._pending)

    @property
    def longest_gap_ns(self) -> int:
        return max(self._gaps + self._pending, default=0)

    @property
    def _period_ns(self) -> float:
        if self._seen_intervals < self.min_intervals or not self._intervals:
            return 0.0
        return self._window_sum_ns / len(self._intervals)

    @property
    def rate_hz(self) -> float:
        period = self._period_ns
        return 1e9 / period if period > 0 else 0.0

    def add(self, t_ns: int) -> bool:
        """Count one message; True when it ends a gap."""
        self.messages += 1
        last, self._last_ns = self._last_ns, t_ns
        if last is None or t_ns < last:  # first message, or the clock went back (sim reset)
            return False
        interval = t_ns - last
        period = self._judged_period_ns if self._period_ns > 0 else 0.0
        if period > 0 and interval > self.factor * period:
            self._pending.append(interval)
            if len(self._pending) == RATE_CHANGE:  # a new rate: measure it afresh
                self._pending.clear()
                self._intervals.clear()
                self._window_sum_ns = self._seen_intervals = 0
                self._judged_period_ns = 0.0
            return bool(self._pending)
        self._gaps += self._pending
        self._pending.clear()
        if len(self._intervals) == WINDOW:
            self._window_sum_ns -= self._intervals[0]
        self._intervals.append(interval)
        self._window_sum_ns += interval
        self._seen_intervals += 1
        if self._seen_intervals % _REFRESH == 0 or self._seen_intervals == self.min_intervals:
            ordered = sorted(self._intervals)
            self._judged_period_ns = float(ordered[int(PERIOD_PERCENTILE * (len(ordered) - 1))])
        return False


@dataclass(frozen=True)
class RecordingHealth:
    """Gaps and drops of every recorded topic."""

    topics: tuple[TopicGaps, ...]
    gap_factor: float

    @property
    def gaps(self) -> int:
        return sum(t.gaps for t in self.topics)

    @property
    def dropped(self) -> int:
        return sum(t.dropped for t in self.topics)

    @property
    def longest(self) -> TopicGaps | None:
        """The topic with the longest gap (None without gaps)."""
        with_gaps = [t for t in self.topics if t.gaps]
        return max(with_gaps, key=lambda t: t.longest_gap_s) if with_gaps else None

    def to_custom_data(self) -> dict[str, str]:
        return {CUSTOM_DATA_KEY: json.dumps({
            "gap_factor": self.gap_factor,
            "topics": {t.topic: {"messages": t.messages, "rate_hz": round(t.rate_hz, 3),
                                 "gaps": t.gaps, "longest_gap_s": round(t.longest_gap_s, 6),
                                 "dropped": t.dropped} for t in self.topics}},
            separators=(",", ":"))}

    @staticmethod
    def from_custom_data(custom_data: Mapping[str, str]) -> RecordingHealth | None:
        """What a bag's metadata says (None when it holds no figures, e.g. another
        recorder's bag, or a file whose metadata was never written)."""
        text = custom_data.get(CUSTOM_DATA_KEY)
        if not text:
            return None
        try:
            data = json.loads(text)
            topics = tuple(TopicGaps(name, int(v["messages"]), float(v["rate_hz"]),
                                     int(v["gaps"]), float(v["longest_gap_s"]),
                                     int(v["dropped"]))
                           for name, v in sorted(data["topics"].items()))
            return RecordingHealth(topics, float(data["gap_factor"]))
        except (ValueError, KeyError, TypeError, AttributeError):
            return None

    def summary_line(self) -> str:
        """"2 gaps (longest 0.420 s on /mocap/uav/pose), 0 dropped by the recorder"."""
        longest = self.longest
        where = (f" (longest {longest.longest_gap_s:.3f} s on {longest.topic})"
                 if longest is not None else "")
        return f"{self.gaps} gaps{where}, {self.dropped} dropped by the recorder"

    def topic_lines(self) -> list[str]:
        """One line per topic with gaps or drops."""
        return [f"{t.topic}: {t.gaps} gaps, longest {t.longest_gap_s:.3f} s at "
                f"{t.rate_hz:.1f} Hz; {t.dropped} dropped"
                for t in self.topics if t.gaps or t.dropped]

    def figures(self) -> dict[str, str]:
        """The figures /diagnostics carries (and the flight report reads back)."""
        longest = self.longest
        return {"gaps": str(self.gaps), "dropped": str(self.dropped),
                "longest gap s": f"{longest.longest_gap_s:.3f}" if longest else "0",
                "longest gap topic": longest.topic if longest else ""}


def report_rows(figures: Mapping[str, str]) -> list[tuple[str, str]]:
    """The flight report's rows from the recorder's figures (`RecordingHealth.figures()`,
    as /diagnostics or the bag's metadata gave them); [] when there are none."""
    if "gaps" not in figures:
        return []
    topic = figures.get("longest gap topic", "")
    longest = f", longest {figures.get('longest gap s', '0')} s on {topic}" if topic else ""
    return [("bag: gaps in the recording", f"{figures['gaps']}{longest}"),
            ("bag: messages dropped by the recorder", figures.get("dropped", "0"))]
