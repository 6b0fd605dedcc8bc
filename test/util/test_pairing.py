"""Exact-stamp pairing (newest-first, bounded, time jumps) and publication gap counting."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from uav_corridor.util.pairing import GapCounter, StampPairer

KEYS = ("segments", "vp", "rotation")


def test_releases_all_values_of_a_stamp_once_complete() -> None:
    pairer: StampPairer[str] = StampPairer(KEYS)
    assert pairer.add("vp", 100, "vp100") is None
    assert pairer.add("segments", 100, "seg100") is None
    assert pairer.add("rotation", 100, "rot100") == {"vp": "vp100", "segments": "seg100",
                                                     "rotation": "rot100"}
    assert pairer.pending == 0
    assert pairer.counts["released"] == 1


def test_interleaved_stamps_pair_correctly() -> None:
    pairer: StampPairer[int] = StampPairer(("a", "b"))
    assert pairer.add("a", 1, 10) is None
    assert pairer.add("a", 2, 20) is None
    assert pairer.add("b", 1, 11) == {"a": 10, "b": 11}
    assert pairer.add("b", 2, 21) == {"a": 20, "b": 21}


def test_completing_a_stamp_discards_older_incomplete_ones() -> None:
    pairer: StampPairer[int] = StampPairer(("a", "b"))
    pairer.add("a", 1, 0)  # frame 1 never gets its "b" (the producer failed on it)
    pairer.add("a", 2, 0)
    assert pairer.add("b", 2, 0) is not None
    assert pairer.pending == 0
    assert pairer.counts["discarded"] == 1
    assert pairer.add("b", 1, 0) is None  # too late now: never processed after a newer frame
    assert pairer.counts["late"] == 1


def test_pending_stamps_are_bounded() -> None:
    pairer: StampPairer[int] = StampPairer(("a", "b"), max_pending=3)
    for stamp in range(10):
        pairer.add("a", stamp, stamp)
    assert pairer.pending == 3
    assert pairer.counts["discarded"] == 7
    assert pairer.add("b", 9, 9) == {"a": 9, "b": 9}


def test_a_clock_jump_back_starts_afresh() -> None:
    pairer: StampPairer[int] = StampPairer(("a", "b"), jump_back=1000)
    pairer.add("a", 50_000, 0)
    pairer.add("b", 50_000, 0)
    pairer.add("a", 10, 1)  # sim reset: time restarts near zero
    assert pairer.add("b", 10, 2) == {"a": 1, "b": 2}
    assert pairer.counts["time jumps"] == 1


def test_duplicate_key_replaces_the_value() -> None:
    pairer: StampPairer[int] = StampPairer(("a", "b"))
    pairer.add("a", 5, 1)
    pairer.add("a", 5, 2)
    assert pairer.add("b", 5, 3) == {"a": 2, "b": 3}
    assert pairer.counts["duplicate"] == 1


@pytest.mark.parametrize(("args", "match"), [((("a", "a"),), "distinct"), (((),), "distinct"),
                                             ((("a",), 0), "max_pending")])
def test_bad_construction(args: tuple[object, ...], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        StampPairer(*args)


def test_unknown_key() -> None:
    with pytest.raises(KeyError, match="unknown key 'x'"):
        StampPairer(("a",)).add("x", 1, 1)


@given(st.permutations([(k, s) for s in range(6) for k in KEYS]))
def test_every_released_set_is_complete_and_stamps_increase(
        arrivals: list[tuple[str, int]]) -> None:
    pairer: StampPairer[tuple[str, int]] = StampPairer(KEYS, max_pending=10)
    released = []
    for key, stamp in arrivals:
        out = pairer.add(key, stamp, (key, stamp))
        if out is not None:
            assert set(out) == set(KEYS)
            assert {value[1] for value in out.values()} == {stamp}
            released.append(stamp)
    assert released == sorted(released)
    assert released[-1] == 5  # the newest stamp is never late nor discarded


def test_gap_counter() -> None:
    gaps = GapCounter()
    assert [gaps.update(s) for s in (1, 2, 5, 6, 6, 1, 3, None)] == [0, 0, 2, 0, 0, 0, 1, 0]
