"""Timed faults on one link, and the clocks they are timed on.

A `Fault` is active on its link's clock from `start_s` for `duration_s` (inf: to the end).
Datagram faults (the UDP proxy): `blackout` (every datagram dropped), `loss` (each dropped
with `probability`), `corrupt` (`flips` random bytes of each XOR-ed with a random non-zero
byte, with `probability`), `truncate` (each cut short to a random length, with `probability`: a
frame that lost bytes on a serial line), `duplicate` (each sent twice, with
`probability`), `reorder` (each held back behind the next `hold` datagrams, with
`probability`). Frame faults (the MJPEG
relay): `freeze` (no frame at all: the stream stalls), `repeat` (the last good frame again:
a hung sensor behind a live encoder), `black` (black frames), `blank` (a corridor-less view:
a featureless wall, the frame's mean colour plus sensor noise).

Clocks: `SimClock` is simulated time as seen on a wire (the Vicon frame numbers; issue 10's
scripts are in sim time so that they hit the same flight moment at any real-time factor);
`WallClock` is seconds since it was made.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass

DATAGRAM_FAULTS = ("blackout", "loss", "corrupt", "truncate", "duplicate", "reorder")
FRAME_FAULTS = ("freeze", "repeat", "black", "blank")
#: forward = client -> target (ground station -> vehicle on the radio link, sim -> ground
#: station on the Vicon link); reply = the way back (MAVLink telemetry)
DIRECTIONS = ("both", "forward", "reply")

Clock = Callable[[], float]


class FaultScriptError(ValueError):
    """A fault or script that cannot be run, with what is wrong."""


@dataclass(frozen=True)
class Fault:
    kind: str
    start_s: float
    duration_s: float = math.inf
    probability: float = 1.0
    flips: int = 1
    hold: int = 1
    direction: str = "both"

    def __post_init__(self) -> None:
        if self.kind not in DATAGRAM_FAULTS + FRAME_FAULTS:
            raise FaultScriptError(f"unknown fault {self.kind!r} (one of "
                                   f"{', '.join(DATAGRAM_FAULTS + FRAME_FAULTS)})")
        if not math.isfinite(self.start_s):
            raise FaultScriptError(f"{self.kind}: start_s must be finite, got {self.start_s}")
        if not self.duration_s > 0:  # also refuses NaN
            raise FaultScriptError(f"{self.kind}: duration_s must be > 0, got "
                                   f"{self.duration_s}")
        if not 0.0 <= self.probability <= 1.0:
            raise FaultScriptError(f"{self.kind}: probability must be in [0, 1], got "
                                   f"{self.probability}")
        if not 1 <= self.flips <= 65507 or not 1 <= self.hold <= 1000:
            raise FaultScriptError(f"{self.kind}: flips must be in 1..65507 and hold in "
                                   f"1..1000, got {self.flips}, {self.hold}")
        if self.direction not in DIRECTIONS:
            raise FaultScriptError(f"{self.kind}: direction must be one of "
                                   f"{', '.join(DIRECTIONS)}, got {self.direction!r}")

    @property
    def end_s(self) -> float:
        return self.start_s + self.duration_s

    def active(self, t_s: float) -> bool:
        return self.start_s <= t_s < self.end_s

    def applies(self, t_s: float, direction: str) -> bool:
        """Active at `t_s` on datagrams going `direction` ('forward' or 'reply')."""
        return self.active(t_s) and self.direction in ("both", direction)

    @property
    def is_frame_fault(self) -> bool:
        return self.kind in FRAME_FAULTS


class FaultSchedule:
    """The faults of one link; faults may be added while the link runs (thread-safe)."""

    def __init__(self, faults: Iterable[Fault] = ()) -> None:
        self._lock = threading.Lock()
        self._faults: tuple[Fault, ...] = ()
        self.extend(faults)

    def add(self, fault: Fault) -> None:
        self.extend((fault,))

    def extend(self, faults: Iterable[Fault]) -> None:
        faults = tuple(faults)
        with self._lock:
            self._faults = self._faults + faults

    @property
    def faults(self) -> tuple[Fault, ...]:
        return self._faults

    def active(self, t_s: float, direction: str = "forward") -> tuple[Fault, ...]:
        """The faults acting on a datagram or frame at `t_s` going `direction`."""
        return tuple(f for f in self._faults if f.applies(t_s, direction))


class SimClock:
    """Simulated time as last seen on a wire: `observe(t)` from the thread that sees it,
    `now()` from any thread (-inf before the first observation). Never goes backwards
    except through `reset()` (a sim restart)."""

    def __init__(self) -> None:
        self._t_s = -math.inf

    def observe(self, t_s: float) -> None:
        if t_s > self._t_s:
            self._t_s = t_s

    def reset(self) -> None:
        self._t_s = -math.inf

    def now(self) -> float:
        return self._t_s

    __call__ = now


class WallClock:
    """Seconds of wall time (monotonic) since the clock was made."""

    def __init__(self, clock: Clock = time.monotonic) -> None:
        self._clock = clock
        self._t0 = clock()

    def now(self) -> float:
        return self._clock() - self._t0

    __call__ = now
