"""The capture thread: reads a FrameSource, stamps each frame at capture, keeps the newest.

`FrameGrabber` owns the source (only its thread touches it): it opens it, reopens a lost live
source with exponential back-off, skips unreadable files, paces files and image sequences to
the requested rate and hands frames on through a `Latest` slot, so a slow consumer drops
frames instead of queueing them. What happens is reported through `on_event` (the node logs
and counts it) and `state`.
"""

from __future__ import annotations

import enum
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np

from uav_corridor.camera.sources import (
    FrameSource,
    SourceEndedError,
    SourceLostError,
    SourceOpenError,
    UnreadableFrameError,
)
from uav_corridor.util.latest import Latest


class Backoff:
    """Exponential back-off delays: initial, initial*factor, ... capped at max_s."""

    def __init__(self, initial_s: float = 0.5, max_s: float = 5.0, factor: float = 2.0) -> None:
        if not 0 < initial_s <= max_s or factor < 1:
            raise ValueError(f"back-off needs 0 < initial_s <= max_s and factor >= 1, got "
                             f"{initial_s}, {max_s}, {factor}")
        self.initial_s, self.max_s, self.factor = initial_s, max_s, factor
        self._next_s = initial_s

    def next_delay_s(self) -> float:
        delay = self._next_s
        self._next_s = min(self._next_s * self.factor, self.max_s)
        return delay

    def reset(self) -> None:
        self._next_s = self.initial_s


class GrabberState(enum.Enum):
    IDLE = "idle"
    OPENING = "opening"
    STREAMING = "streaming"
    BACKING_OFF = "waiting to reopen"
    ENDED = "source ended"
    STOPPED = "stopped"


class EventKind(enum.Enum):
    OPENED = "opened"
    OPEN_FAILED = "open failed"
    LOST = "lost"
    UNREADABLE = "unreadable frame"
    ENDED = "ended"


@dataclass(frozen=True)
class GrabberEvent:
    kind: EventKind
    message: str
    retry_in_s: float | None = None


@dataclass(frozen=True)
class Frame:
    """A captured image (as the source delivered it) and its capture stamp (clock_ns)."""

    image: np.ndarray
    stamp_ns: int
    index: int


class FrameGrabber:
    """Capture thread around a FrameSource; newest frame in `frames`."""

    def __init__(self, source: FrameSource, clock_ns: Callable[[], int], *,
                 rate_hz: float = 0.0, backoff: Backoff | None = None,
                 on_event: Callable[[GrabberEvent], None] | None = None,
                 on_frame: Callable[[], None] | None = None) -> None:
        """`on_event` and `on_frame` (a new frame is in `frames`) run in the capture thread."""
        self.source = source
        self.frames: Latest[Frame] = Latest()
        self._clock_ns = clock_ns
        self._rate_hz = rate_hz
        self._backoff = backoff or Backoff()
        self._on_event = on_event or (lambda event: None)
        self._on_frame = on_frame or (lambda: None)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._state = GrabberState.IDLE
        self._captured = 0

    @property
    def state(self) -> GrabberState:
        return self._state

    @property
    def captured(self) -> int:
        return self._captured

    def start(self) -> FrameGrabber:
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, daemon=True,
                                            name=f"grab {self.source.spec.describe()}")
            self._thread.start()
        return self

    def stop(self, timeout_s: float = 2.0) -> bool:
        """Ask the thread to end (it finishes a blocking read first); True if it ended."""
        self._stop.set()
        self.frames.close()
        if self._thread is not None:
            self._thread.join(timeout_s)
            return not self._thread.is_alive()
        return True

    def _emit(self, kind: EventKind, message: str, retry_in_s: float | None = None) -> None:
        self._on_event(GrabberEvent(kind, message, retry_in_s))

    def _run(self) -> None:
        try:
            while not self._stop.is_set():
                if not self._open():
                    continue
                self._stream()
        finally:
            self.source.close()
            if self._state is not GrabberState.ENDED:
                self._state = GrabberState.STOPPED

    def _open(self) -> bool:
        self._state = GrabberState.OPENING
        try:
            self.source.open()
        except (SourceOpenError, cv2.error) as exc:
            self._back_off(EventKind.OPEN_FAILED, str(exc))
            return False
        self._emit(EventKind.OPENED, f"opened {self.source.spec.describe()}")
        self._state = GrabberState.STREAMING
        return True

    def _back_off(self, kind: EventKind, message: str) -> None:
        delay = self._backoff.next_delay_s()
        self._state = GrabberState.BACKING_OFF
        self._emit(kind, message, delay)
        self._stop.wait(delay)

    def _stream(self) -> None:
        """Read until the source ends, is lost or the grabber stops."""
        period = self.source.period_s(self._rate_hz)
        next_t = time.monotonic()
        while not self._stop.is_set():
            try:
                image = self.source.read()
            except UnreadableFrameError as exc:
                self._emit(EventKind.UNREADABLE, str(exc))
                continue
            except SourceEndedError as exc:
                self._state = GrabberState.ENDED
                self._emit(EventKind.ENDED, str(exc))
                self._stop.set()
                return
            except (SourceLostError, SourceOpenError, cv2.error) as exc:
                self.source.close()
                self._back_off(EventKind.LOST, str(exc))
                return
            self._backoff.reset()
            self._captured += 1
            self.frames.put(Frame(image, self._clock_ns(), self._captured))
            self._on_frame()
            if period is not None:
                next_t = self._pace(next_t, period)

    def _pace(self, next_t: float, period_s: float) -> float:
        """Wait for the next frame time; a late grabber restarts the schedule, never bursts."""
        next_t += period_s
        now = time.monotonic()
        if next_t < now - period_s:
            return now
        self._stop.wait(max(0.0, next_t - now))
        return next_t
