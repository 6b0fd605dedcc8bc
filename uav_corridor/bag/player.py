"""Playback schedule of a bag: which messages go out, on which topic, and when.

Pure timing logic (no ROS): the player node publishes the events of `Playback.events()` at
their due times. A message recorded at log time t is due `(t - t_start) / rate` seconds of
wall time after playback started, where t_start is the bag's first log time plus
`start_offset_s`; at rate 0 everything is due at once (as fast as possible). When `/clock`
is published, a clock event with the bag time goes out every `clock_period_s` of bag time,
always before the messages it covers, so `use_sim_time` consumers never see a message stamped
ahead of their clock. Looping replays the bag again right after its last message (bag time,
and so /clock, jumps back to the start).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

from uav_corridor.bag import definitions
from uav_corridor.bag.errors import BagConfigError, UnknownMessageTypeError
from uav_corridor.bag.reader import BagReader, BagSummary, RawMessage, TopicSummary

CLOCK_TOPIC = "/clock"


def parse_remappings(items: Sequence[str]) -> dict[str, str]:
    """["/from:=/to", ...] -> {"/from": "/to"}; raises BagConfigError on a malformed item."""
    out: dict[str, str] = {}
    for item in items:
        source, sep, target = item.partition(":=")
        if not sep or not source.strip() or not target.strip():
            raise BagConfigError(f"remapping '{item}' is not of the form /from:=/to")
        out[source.strip()] = target.strip()
    return out


@dataclass(frozen=True)
class PlaybackOptions:
    """What to play and how fast."""

    rate: float = 1.0
    loop: bool = False
    start_offset_s: float = 0.0
    #: original topic names to play (empty = all)
    topics: tuple[str, ...] = ()
    #: "/from:=/to" remappings of original topic names
    remap: tuple[str, ...] = ()
    #: bag-time period of /clock events (0 = no /clock; the bag's own /clock is then played)
    clock_period_s: float = 0.01

    def __post_init__(self) -> None:
        if self.rate < 0:
            raise BagConfigError(f"rate {self.rate} must be >= 0 (0 = as fast as possible)")
        if self.start_offset_s < 0:
            raise BagConfigError(f"start_offset_s {self.start_offset_s} must be >= 0")
        if self.clock_period_s < 0:
            raise BagConfigError(f"clock_period_s {self.clock_period_s} must be >= 0")
        parse_remappings(self.remap)


@dataclass(frozen=True)
class PlayedTopic:
    """A topic the player publishes: original name, output name, type and recorded QoS."""

    source: str
    target: str
    type_name: str
    offered_qos_profiles: str
    message_count: int


@dataclass(frozen=True)
class PlaybackEvent:
    """One thing to publish `due_s` wall seconds after playback start (a clock tick when
    `message` is None)."""

    due_s: float
    bag_time_ns: int
    topic: str
    message: RawMessage | None


def due_s(bag_time_ns: int, start_ns: int, rate: float) -> float:
    """Wall-clock offset of a bag time from the playback start (0 at rate 0)."""
    if rate == 0:
        return 0.0
    return max(0, bag_time_ns - start_ns) * 1e-9 / rate


class Playback:
    """The events of playing one bag with `PlaybackOptions` (reads the bag lazily)."""

    def __init__(self, path: str | Path, options: PlaybackOptions) -> None:
        self.options = options
        self.reader = BagReader(path)
        self.summary: BagSummary = self.reader.summary()
        remap = parse_remappings(options.remap)
        wanted = set(options.topics)
        unknown = wanted - {t.name for t in self.summary.topics}
        if unknown:
            raise BagConfigError(f"topics not in the bag: {', '.join(sorted(unknown))}")
        self.topics = tuple(
            PlayedTopic(t.name, remap.get(t.name, t.name), t.type_name,
                        t.offered_qos_profiles, t.message_count)
            for t in self.summary.topics
            if (not wanted or t.name in wanted) and self._playable(t)
            and not (options.clock_period_s > 0 and t.name == CLOCK_TOPIC))
        targets = [t.target for t in self.topics]
        clashes = sorted({t for t in targets if targets.count(t) > 1})
        if clashes:
            raise BagConfigError(f"remapping sends several topics to {', '.join(clashes)}")
        self.start_ns = self.summary.start_ns + round(options.start_offset_s * 1e9)

    def _playable(self, topic: TopicSummary) -> bool:
        """Whether a topic's messages can be published here (warns once when not)."""
        reason = ""
        if topic.schema_encoding != "ros2msg" or topic.serialization_format != "cdr":
            reason = (f"schema encoding '{topic.schema_encoding}' / message encoding "
                      f"'{topic.serialization_format}' is not ros2msg/cdr")
        else:
            try:
                definitions.message_class(topic.type_name)
            except UnknownMessageTypeError as exc:
                reason = str(exc)
        if reason:
            self.reader.warn(topic.name, f"skipping topic '{topic.name}': {reason}")
        return not reason

    @property
    def problems(self) -> list[str]:
        """Damage found so far (the summary's, then whatever playback ran into)."""
        return list(dict.fromkeys([*self.summary.problems, *self.reader.problems]))

    def events(self) -> Iterator[PlaybackEvent]:
        """Clock ticks and messages in playback order, with their due times; endless when
        looping (each pass re-reads the bag)."""
        opts = self.options
        targets = {t.source: t.target for t in self.topics}
        period_ns = round(opts.clock_period_s * 1e9)
        pass_offset_s = 0.0
        reader = self.reader
        while True:
            last_clock: int | None = None
            for raw in reader.messages(targets, self.start_ns):
                t = raw.log_time_ns
                if period_ns:
                    if last_clock is None:
                        last_clock = self.start_ns
                        yield self._clock(pass_offset_s, last_clock)
                    while t - last_clock >= period_ns:
                        last_clock += period_ns
                        yield self._clock(pass_offset_s, last_clock)
                yield PlaybackEvent(pass_offset_s + due_s(t, self.start_ns, opts.rate), t,
                                    targets[raw.topic], raw)
            if not opts.loop or not any(t.message_count for t in self.topics):
                return
            pass_offset_s += due_s(self.summary.end_ns, self.start_ns, opts.rate)
            reader = BagReader(self.reader.path)  # later passes: problems already reported

    def _clock(self, pass_offset_s: float, bag_ns: int) -> PlaybackEvent:
        return PlaybackEvent(pass_offset_s + due_s(bag_ns, self.start_ns, self.options.rate),
                             bag_ns, CLOCK_TOPIC, None)


class ReadAhead:
    """Events pulled from the bag before they are due, so that reading and decompressing a
    chunk happens while the player waits, not between an event's due time and its
    publication. Bounded in events and in message bytes."""

    def __init__(self, events: Iterator[PlaybackEvent], max_events: int = 512,
                 max_bytes: int = 64 << 20) -> None:
        self._events = events
        self._queue: deque[PlaybackEvent] = deque()
        self._bytes = 0
        self._exhausted = False
        self.max_events, self.max_bytes = max_events, max_bytes

    def __len__(self) -> int:
        return len(self._queue)

    def _pull(self) -> bool:
        try:
            event = next(self._events)
        except StopIteration:
            self._exhausted = True
            return False
        self._queue.append(event)
        self._bytes += len(event.message.data) if event.message else 0
        return True

    def pop(self) -> PlaybackEvent | None:
        """The next event (read now if nothing is buffered); None at the end."""
        if not self._queue and (self._exhausted or not self._pull()):
            return None
        event = self._queue.popleft()
        self._bytes -= len(event.message.data) if event.message else 0
        return event

    def fill(self, keep_going: Callable[[], bool]) -> None:
        """Read ahead while `keep_going()` (time left before the next due event) and the
        buffer has room."""
        while (not self._exhausted and len(self._queue) < self.max_events
               and self._bytes < self.max_bytes and keep_going()):
            self._pull()
