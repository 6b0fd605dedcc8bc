"""Recording core: which topics to record, and a writer thread that never blocks a callback.

`TopicSelection` decides from a topic name alone (explicit list, `re.search` regex, all,
exclusion regex, hidden topics); the node asks it about every topic the graph shows, also
ones that appear later. `Recorder` takes serialized messages from subscription callbacks,
stamps them (log time = receive time, publish time = header stamp when the type starts with
a std_msgs/Header) and hands them to a `BagWriter` running on its own thread, so chunk
compression and disk writes never delay the executor. The queue between them is bounded in
bytes; a message that does not fit is dropped and counted, never silently lost. The writer
thread also counts each topic's gaps against its measured rate (`bag.gaps`, R9) and hands
them, with the drops, to the bag's metadata.
"""

from __future__ import annotations

import queue
import re
import threading
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from uav_corridor.bag import definitions
from uav_corridor.bag.errors import BagConfigError, BagError, BagWriteError
from uav_corridor.bag.gaps import GapCounter, RecordingHealth, TopicGaps
from uav_corridor.bag.writer import BagWriter, WriterOptions, check_output, header_stamp_ns


def is_hidden(topic: str) -> bool:
    """ROS hides names with a component starting with '_' (e.g. action internals)."""
    return any(part.startswith("_") for part in topic.split("/"))


@dataclass(frozen=True)
class TopicSelection:
    """Which topics to record: listed ones always; else all or regex matches, minus hidden
    topics (unless `include_hidden`) and `exclude_regex` matches."""

    topics: tuple[str, ...] = ()
    regex: str = ""
    exclude_regex: str = ""
    all_topics: bool = False
    include_hidden: bool = False

    def __post_init__(self) -> None:
        for name, pattern in (("regex", self.regex), ("exclude_regex", self.exclude_regex)):
            try:
                re.compile(pattern)
            except re.error as exc:
                raise BagConfigError(f"{name} '{pattern}' is not a valid regex: {exc}") from None

    @property
    def empty(self) -> bool:
        """Nothing is selected: no topic can ever match."""
        return not (self.topics or self.regex or self.all_topics)

    def matches(self, topic: str) -> bool:
        if topic in self.topics:
            return True
        if is_hidden(topic) and not self.include_hidden:
            return False
        if self.exclude_regex and re.search(self.exclude_regex, topic):
            return False
        return self.all_topics or bool(self.regex and re.search(self.regex, topic))


@dataclass(frozen=True)
class RecorderStats:
    """Counters of a recorder (for /diagnostics and the CLI)."""

    received: int
    written: int
    dropped: int
    queued_bytes: int
    files: tuple[Path, ...]


_STOP = object()


class Recorder:
    """Topics in, bag out; `record` is thread-safe and never waits for the disk.

    The bag is created with the first topic (`add_topic`), so a recorder that never matches
    a topic leaves no empty bag behind; the output path is checked at construction.
    """

    def __init__(self, path: str | Path, selection: TopicSelection,
                 options: WriterOptions | None = None,
                 max_queue_bytes: int = 256 * 1024 * 1024, gap_factor: float = 3.0,
                 gap_min_intervals: int = 20, gap_exclude_regex: str = "") -> None:
        self.selection = selection
        self.max_queue_bytes = max_queue_bytes
        self.gap_factor, self.gap_min_intervals = gap_factor, gap_min_intervals
        try:
            self._gap_exclude = re.compile(gap_exclude_regex) if gap_exclude_regex else None
        except re.error as exc:
            raise BagConfigError(f"gap_exclude_regex '{gap_exclude_regex}' is not a valid "
                                 f"regex: {exc}") from None
        self._gaps: dict[str, GapCounter] = {}
        self._dropped_by_topic: dict[str, int] = {}
        self.path = Path(path)
        self._options = options or WriterOptions()
        check_output(self.path, self._options)
        self._writer: BagWriter | None = None
        self._queue: queue.SimpleQueue[Any] = queue.SimpleQueue()
        self._lock = threading.Lock()
        self._stamped: dict[str, bool] = {}
        self._queued_bytes = 0
        self._received = self._written = self._dropped = 0
        self._error: BagError | None = None
        self._closed = False
        self._thread = threading.Thread(target=self._run, name="bag-writer", daemon=True)
        self._thread.start()

    @property
    def topics(self) -> tuple[str, ...]:
        return tuple(self._stamped)

    def wants(self, topic: str) -> bool:
        return topic not in self._stamped and self.selection.matches(topic)

    def add_topic(self, topic: str, type_name: str, offered_qos_profiles: str = "",
                  type_hash: str = "", stamped: bool | None = None) -> None:
        """Start recording a topic; raises DefinitionNotFoundError / UnknownMessageTypeError
        here (not on the writer thread) when the type cannot be recorded. `stamped` (the
        type starts with a Header) is looked up from the installed class unless given: a
        type that is not installed (tf2_msgs) can be recorded from its bytes that way."""
        if stamped is None:
            stamped = definitions.has_header(definitions.message_class(type_name))
        definitions.message_definition(type_name)
        with self._lock:
            if self._closed:
                return
            if self._writer is None:
                self._writer = BagWriter(self.path, self._options, self._custom_data)
            self._stamped[topic] = stamped
            if self._gap_exclude is None or not self._gap_exclude.search(topic):
                self._gaps[topic] = GapCounter(self.gap_factor, self.gap_min_intervals)
        self._queue.put(("topic", topic, type_name, offered_qos_profiles, type_hash or None))

    def record(self, topic: str, data: bytes, receive_time_ns: int) -> bool:
        """Queue one message; False when it was dropped (queue full). Messages arriving
        after `close` are ignored (the recording is over), not counted as drops."""
        if self._error is not None:
            raise self._error
        stamped = self._stamped.get(topic)
        if stamped is None:
            raise BagWriteError(f"topic '{topic}' was not added before recording")
        publish_ns = header_stamp_ns(data) if stamped else None
        with self._lock:
            if self._closed:
                return True
            self._received += 1
            if self._queued_bytes + len(data) > self.max_queue_bytes:
                self._dropped += 1
                self._dropped_by_topic[topic] = self._dropped_by_topic.get(topic, 0) + 1
                return False
            self._queued_bytes += len(data)
        self._queue.put((topic, data, receive_time_ns, publish_ns))
        return True

    def stats(self) -> RecorderStats:
        with self._lock:
            files = tuple(self._writer.files) if self._writer else ()
            return RecorderStats(self._received, self._written, self._dropped,
                                 self._queued_bytes, files)

    def health(self) -> RecordingHealth:
        """Gaps (of what was written) and drops per recorded topic, so far."""
        with self._lock:
            dropped = dict(self._dropped_by_topic)
            counters = dict(self._gaps)
            recorded = sorted(self._stamped)
        topics = []
        for topic in recorded:
            counter = counters.get(topic)
            if counter is None and not dropped.get(topic):
                continue  # not judged for gaps (gap_exclude_regex) and nothing dropped
            topics.append(TopicGaps(
                topic, counter.messages if counter else 0, counter.rate_hz if counter else 0.0,
                counter.gaps if counter else 0,
                counter.longest_gap_ns * 1e-9 if counter else 0.0, dropped.get(topic, 0)))
        return RecordingHealth(tuple(topics), self.gap_factor)

    def _custom_data(self) -> dict[str, str]:
        return self.health().to_custom_data()

    @property
    def error(self) -> BagError | None:
        """The error that stopped the writer thread, if any."""
        return self._error

    def close(self) -> RecorderStats:
        """Write everything queued, finish the bag, stop the thread; idempotent."""
        with self._lock:
            already, self._closed = self._closed, True
        if not already:
            self._queue.put(_STOP)
        self._thread.join()
        return self.stats()

    def _run(self) -> None:
        while True:
            try:
                item = self._queue.get(timeout=0.05)
            except queue.Empty:
                if self._writer is not None:
                    self._guard(self._writer.flush_stale)
                continue
            writer = self._writer
            if item is _STOP:
                if writer is not None:
                    self._guard(writer.close)
                return
            assert writer is not None  # a topic was added before anything else was queued
            if item[0] == "topic":
                self._guard(writer.add_topic, *item[1:])
                continue
            topic, data, log_ns, publish_ns = item
            written = self._guard(writer.write, topic, data, log_ns, publish_ns)
            with self._lock:
                self._queued_bytes -= len(data)
                if written:
                    self._written += 1
                else:
                    self._dropped += 1
                    self._dropped_by_topic[topic] = self._dropped_by_topic.get(topic, 0) + 1
            counter = self._gaps.get(topic)
            if written and counter is not None:
                counter.add(log_ns if publish_ns is None else publish_ns)
            self._guard(writer.flush_stale)

    def _guard(self, action: Callable[..., Any], *args: Any) -> bool:
        """Run a writer call; remember the first error instead of killing the thread."""
        if self._error is not None:
            return False
        try:
            action(*args)
        except BagError as exc:
            self._error = exc
            return False
        return True
