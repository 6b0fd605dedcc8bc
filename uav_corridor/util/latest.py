"""A newest-value-only hand-off between threads (no queue, so latency never builds up).

A producer `put`s values; consumers wait for a value newer than the one they last took and
always get the newest. Values overwritten before a consumer took them are the frames it
dropped: the sequence-number gap tells each consumer how many.
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Generic, TypeVar

T = TypeVar("T")


@dataclass(frozen=True)
class Update(Generic[T]):
    """A value and its sequence number (1 for the first value put)."""

    seq: int
    value: T


class Latest(Generic[T]):
    """The newest value put, with blocking waits for a newer one; thread-safe."""

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self._update: Update[T] | None = None
        self._closed = False

    def put(self, value: T) -> int:
        """Replace the newest value; returns its sequence number."""
        with self._cond:
            seq = 1 if self._update is None else self._update.seq + 1
            self._update = Update(seq, value)
            self._cond.notify_all()
            return seq

    def get(self) -> Update[T] | None:
        with self._cond:
            return self._update

    def wait_newer(self, seq: int, timeout_s: float | None) -> Update[T] | None:
        """The newest update if its seq is above `seq`; None on timeout or when closed."""
        with self._cond:
            self._cond.wait_for(lambda: self._closed or self._newer(seq), timeout_s)
            return None if self._closed or not self._newer(seq) else self._update

    def updates(self, poll_s: float = 0.5) -> Iterator[Update[T]]:
        """Each newest update once until `close()`, skipping those that came meanwhile."""
        seq = 0
        while not self.closed:
            update = self.wait_newer(seq, poll_s)
            if update is not None:
                seq = update.seq
                yield update

    @property
    def closed(self) -> bool:
        with self._cond:
            return self._closed

    def close(self) -> None:
        """Wake every waiter; `updates()` ends. Further puts are still stored."""
        with self._cond:
            self._closed = True
            self._cond.notify_all()

    def _newer(self, seq: int) -> bool:
        return self._update is not None and self._update.seq > seq
