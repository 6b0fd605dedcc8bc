"""Pairing messages of several topics by identical stamp, and counting dropped messages.

message_filters is not available in this environment; `StampPairer` is the small exact-time
synchroniser the vision nodes need: values of a fixed set of keys (topics) are collected per
stamp and released together once every key has arrived. It is newest-first: completing a
stamp discards every older incomplete stamp (those frames will not be processed anymore), a
bounded number of incomplete stamps is kept, and a value older than the last released stamp is
refused, unless it is older by more than `jump_back` (the clock jumped back: a bag loop or a sim
reset), which starts afresh. `GapCounter` counts the messages lost between two received
publication sequence numbers.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Hashable, Iterable
from typing import Generic, TypeVar

T = TypeVar("T")


class StampPairer(Generic[T]):
    """Exact-stamp synchroniser of `keys`; stamps are integers (e.g. nanoseconds)."""

    def __init__(self, keys: Iterable[Hashable], max_pending: int = 10,
                 jump_back: int = 1_000_000_000) -> None:
        self.keys = tuple(keys)
        if len(set(self.keys)) != len(self.keys) or not self.keys:
            raise ValueError(f"keys must be distinct and non-empty, got {self.keys}")
        if max_pending < 1:
            raise ValueError(f"max_pending must be >= 1, got {max_pending}")
        self.max_pending = max_pending
        self.jump_back = jump_back
        self._pending: dict[int, dict[Hashable, T]] = {}
        self._last_released: int | None = None
        #: "released", "discarded" (incomplete stamps given up), "late" (refused),
        #: "duplicate" (a key's value replaced), "time jumps" (restarts)
        self.counts: Counter[str] = Counter()

    @property
    def pending(self) -> int:
        return len(self._pending)

    def add(self, key: Hashable, stamp: int, value: T) -> dict[Hashable, T] | None:
        """Store a value; returns every key's value for `stamp` once all have arrived."""
        if key not in self.keys:
            raise KeyError(f"unknown key {key!r} (expected one of {self.keys})")
        if self._last_released is not None and stamp <= self._last_released:
            if stamp >= self._last_released - self.jump_back:
                self.counts["late"] += 1
                return None
            self.counts["time jumps"] += 1
            self.reset()
        entry = self._pending.setdefault(stamp, {})
        if key in entry:
            self.counts["duplicate"] += 1
        entry[key] = value
        if len(entry) == len(self.keys):
            return self._release(stamp)
        while len(self._pending) > self.max_pending:
            self._discard(min(self._pending))
        return None

    def _release(self, stamp: int) -> dict[Hashable, T]:
        for older in [s for s in self._pending if s < stamp]:
            self._discard(older)
        self._last_released = stamp
        self.counts["released"] += 1
        return self._pending.pop(stamp)

    def _discard(self, stamp: int) -> None:
        del self._pending[stamp]
        self.counts["discarded"] += 1

    def reset(self) -> None:
        """Forget everything (e.g. when time jumps back: a bag loop or a sim reset)."""
        self._pending.clear()
        self._last_released = None


class GapCounter:
    """Messages missed between publication sequence numbers (1, 2, 3, ... per publisher)."""

    def __init__(self) -> None:
        self._last: int | None = None

    def update(self, seq: int | None) -> int:
        """How many messages were lost just before this one (0 when unknown or restarted)."""
        if seq is None:
            return 0
        last, self._last = self._last, seq
        if last is None or seq <= last:  # first message, or the publisher restarted
            return 0
        return seq - last - 1
