"""Playback schedule: due times, rate 0, start offset, loop, /clock ticks, filter, remap."""

from __future__ import annotations

from itertools import islice, pairwise
from typing import Any

import pytest
from hypothesis import given
from hypothesis import strategies as st

from uav_corridor.bag.errors import BagConfigError
from uav_corridor.bag.player import (
    CLOCK_TOPIC,
    Playback,
    PlaybackOptions,
    ReadAhead,
    due_s,
    parse_remappings,
)

from .conftest import PERIOD_NS, T0_NS

POSE = "/mocap/uav/pose"
IMAGE = "/camera/image_raw"


def _messages(events: Any) -> list[Any]:
    return [e for e in events if e.message is not None]


@pytest.mark.parametrize("rate", [1.0, 2.0, 0.5])
def test_due_times_reproduce_the_recorded_gaps_scaled_by_rate(sample_bag: Any,
                                                              rate: float) -> None:
    path, written = sample_bag(rounds=5, topics={POSE, IMAGE})
    played = _messages(Playback(path, PlaybackOptions(rate=rate, clock_period_s=0)).events())
    assert [(e.topic, e.bag_time_ns) for e in played] == [(t, ns) for t, _, ns in written]
    for event, (_, _, ns) in zip(played, written, strict=True):
        assert event.due_s == pytest.approx((ns - T0_NS) * 1e-9 / rate, abs=1e-9)
        assert event.message.data  # the recorded CDR bytes go out unchanged


def test_rate_zero_is_due_at_once(sample_bag: Any) -> None:
    path, _ = sample_bag(rounds=3, topics={POSE})
    events = list(Playback(path, PlaybackOptions(rate=0)).events())
    assert {e.due_s for e in events} == {0.0}
    assert len(_messages(events)) == 3


def test_start_offset_skips_and_shifts(sample_bag: Any) -> None:
    path, written = sample_bag(rounds=6, topics={POSE})
    playback = Playback(path, PlaybackOptions(start_offset_s=0.02, clock_period_s=0))
    played = _messages(playback.events())
    assert [e.bag_time_ns for e in played] == [ns for *_, ns in written
                                               if ns >= T0_NS + 20_000_000]
    assert played[0].due_s == 0.0
    assert played[1].due_s == pytest.approx(PERIOD_NS * 1e-9)


def test_clock_ticks_cover_every_message_before_it(sample_bag: Any) -> None:
    path, written = sample_bag(rounds=5, topics={POSE})
    period_ns = 4_000_000
    events = list(Playback(path, PlaybackOptions(clock_period_s=period_ns * 1e-9)).events())
    clocks = [e.bag_time_ns for e in events if e.message is None]
    assert all(e.topic == CLOCK_TOPIC for e in events if e.message is None)
    assert clocks[0] == written[0][2]
    assert all(b - a == period_ns for a, b in pairwise(clocks))
    latest_clock = None
    for event in events:  # never a message more than a period ahead of the clock
        if event.message is None:
            latest_clock = event.bag_time_ns
        else:
            assert latest_clock is not None
            assert 0 <= event.bag_time_ns - latest_clock < period_ns
    assert clocks[-1] >= written[-1][2] - period_ns


def test_loop_replays_after_the_end(sample_bag: Any) -> None:
    path, written = sample_bag(rounds=3, topics={POSE})
    events = _messages(islice(Playback(path, PlaybackOptions(loop=True, clock_period_s=0))
                              .events(), 7))
    times = [e.bag_time_ns for e in events]
    assert times == [ns for *_, ns in written] * 2 + [written[0][2]]
    span_s = (written[-1][2] - written[0][2]) * 1e-9
    assert events[3].due_s == pytest.approx(span_s)  # pass 2 starts where pass 1 ended
    assert events[4].due_s == pytest.approx(span_s + PERIOD_NS * 1e-9)


def test_topic_filter_and_remapping(sample_bag: Any) -> None:
    path, _ = sample_bag(rounds=2)
    playback = Playback(path, PlaybackOptions(topics=(POSE, IMAGE),
                                              remap=(f"{IMAGE}:=/replay/image",)))
    assert {(t.source, t.target) for t in playback.topics} == {
        (POSE, POSE), (IMAGE, "/replay/image")}
    assert {e.topic for e in _messages(playback.events())} == {POSE, "/replay/image"}


def test_bag_clock_is_replaced_by_the_players_clock_unless_disabled(sample_bag: Any) -> None:
    path, _ = sample_bag(rounds=2)
    with_clock = Playback(path, PlaybackOptions(clock_period_s=0.01))
    assert CLOCK_TOPIC not in {t.source for t in with_clock.topics}
    without = Playback(path, PlaybackOptions(clock_period_s=0))
    assert CLOCK_TOPIC in {t.source for t in without.topics}


@pytest.mark.parametrize(("options", "match"), [
    ({"rate": -1}, "rate"), ({"start_offset_s": -0.1}, "start_offset_s"),
    ({"remap": ("/a=/b",)}, "not of the form"), ({"remap": (":=/b",)}, "not of the form"),
    ({"clock_period_s": -1}, "clock_period_s")])
def test_bad_options(options: dict[str, Any], match: str) -> None:
    with pytest.raises(BagConfigError, match=match):
        PlaybackOptions(**options)


def test_unknown_filter_topic_and_remap_clash(sample_bag: Any) -> None:
    path, _ = sample_bag(rounds=1)
    with pytest.raises(BagConfigError, match="topics not in the bag: /nope"):
        Playback(path, PlaybackOptions(topics=("/nope",)))
    with pytest.raises(BagConfigError, match="several topics to /same"):
        Playback(path, PlaybackOptions(remap=(f"{POSE}:=/same", f"{IMAGE}:=/same")))


@given(st.lists(st.tuples(st.from_regex(r"/[a-z_/]{1,12}", fullmatch=True),
                          st.from_regex(r"/[a-z_/]{1,12}", fullmatch=True)), max_size=5))
def test_remappings_parse(pairs: list[tuple[str, str]]) -> None:
    assert parse_remappings([f"{a}:={b}" for a, b in pairs]) == dict(pairs)


@given(st.integers(0, 10**12), st.integers(0, 10**12),
       st.floats(0.01, 100, allow_nan=False))
def test_due_s_is_scaled_and_never_negative(t: int, start: int, rate: float) -> None:
    value = due_s(t, start, rate)
    assert value >= 0
    assert value == pytest.approx(max(0, t - start) * 1e-9 / rate)
    assert due_s(t, start, 0) == 0


def test_read_ahead_keeps_order_and_its_bounds(sample_bag: Any) -> None:
    path, _ = sample_bag(rounds=6, topics={POSE, IMAGE})
    expected = [(e.topic, e.bag_time_ns) for e in Playback(path, PlaybackOptions()).events()]
    image_bytes = 320 * 240 * 3
    ahead = ReadAhead(Playback(path, PlaybackOptions()).events(), max_events=5,
                      max_bytes=2 * image_bytes)
    ahead.fill(lambda: False)
    assert len(ahead) == 0  # nothing read without time to spare
    ahead.fill(lambda: True)
    assert 0 < len(ahead) <= 5
    got = []
    while (event := ahead.pop()) is not None:
        got.append((event.topic, event.bag_time_ns))
        ahead.fill(lambda: True)
        assert len(ahead) <= 5
        assert sum(len(e.message.data) for e in ahead._queue if e.message) < 3 * image_bytes
    assert got == expected
    assert ahead.pop() is None
