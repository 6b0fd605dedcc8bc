"""Capture thread: back-off, reopening a lost stream, skipping, ending, newest-frame-only."""

from __future__ import annotations

import itertools
import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from uav_corridor.camera.grabber import (
    Backoff,
    EventKind,
    FrameGrabber,
    GrabberEvent,
    GrabberState,
)
from uav_corridor.camera.mjpeg import MjpegServer
from uav_corridor.camera.sources import (
    CaptureOptions,
    SourceEndedError,
    SourceKind,
    SourceLostError,
    SourceOpenError,
    SourceSpec,
    UnreadableFrameError,
    open_source,
    parse_source,
)


def wait_for(predicate: Callable[[], bool], timeout_s: float = 10.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.005)
    return predicate()


class ScriptedSource:
    """A FrameSource that plays a script: 'fail' an open, then frames / errors per read."""

    spec = SourceSpec(SourceKind.STREAM, "scripted://")

    def __init__(self, opens: list[bool], reads: list[object]) -> None:
        self._opens = iter(opens)
        self._reads = iter(reads)
        self.closed = 0

    def open(self) -> None:
        if not next(self._opens, True):
            raise SourceOpenError("scripted open failure")

    def read(self) -> np.ndarray:
        item = next(self._reads, SourceEndedError("script done"))
        if isinstance(item, Exception):
            raise item
        return np.full((4, 4, 3), item, np.uint8)

    def close(self) -> None:
        self.closed += 1

    def period_s(self, rate_hz: float) -> float | None:
        return None


class Recorder:
    def __init__(self) -> None:
        self.events: list[GrabberEvent] = []
        self.lock = threading.Lock()

    def __call__(self, event: GrabberEvent) -> None:
        with self.lock:
            self.events.append(event)

    def kinds(self) -> list[EventKind]:
        with self.lock:
            return [e.kind for e in self.events]


def test_backoff_doubles_up_to_the_cap_and_resets() -> None:
    backoff = Backoff(0.5, 3.0)
    assert [backoff.next_delay_s() for _ in range(5)] == [0.5, 1.0, 2.0, 3.0, 3.0]
    backoff.reset()
    assert backoff.next_delay_s() == 0.5


@pytest.mark.parametrize(("args", "match"), [((0.0, 1.0), "initial_s"), ((2.0, 1.0), "max_s"),
                                             ((0.1, 1.0, 0.5), "factor")])
def test_backoff_rejects_bad_settings(args: tuple[float, ...], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        Backoff(*args)


def test_grabber_backs_off_reopens_skips_and_ends() -> None:
    source = ScriptedSource(
        opens=[False, False, True, True],
        reads=[10, UnreadableFrameError("bad file"), 20, SourceLostError("gone"), 30,
               SourceEndedError("end")])
    recorder = Recorder()
    clock = itertools.count(1000, 1000)
    grabber = FrameGrabber(source, lambda: next(clock), backoff=Backoff(0.001, 0.004),
                           on_event=recorder).start()
    assert wait_for(lambda: grabber.state is GrabberState.ENDED)
    assert recorder.kinds() == [EventKind.OPEN_FAILED, EventKind.OPEN_FAILED, EventKind.OPENED,
                                EventKind.UNREADABLE, EventKind.LOST, EventKind.OPENED,
                                EventKind.ENDED]
    retries = [e.retry_in_s for e in recorder.events if e.retry_in_s is not None]
    assert retries == [0.001, 0.002, 0.001]  # reset by the frames read before the loss
    last = grabber.frames.get()
    assert last is not None and last.value.index == 3 and last.value.image[0, 0, 0] == 30
    assert last.value.stamp_ns == 3000  # stamped with the injected clock at capture
    assert grabber.captured == 3
    assert grabber.stop()
    assert source.closed >= 2


def test_stop_interrupts_the_back_off_wait() -> None:
    source = ScriptedSource(opens=[False] * 100, reads=[])
    grabber = FrameGrabber(source, time.monotonic_ns, backoff=Backoff(60.0, 60.0)).start()
    assert wait_for(lambda: grabber.state is GrabberState.BACKING_OFF)
    assert grabber.stop(timeout_s=5.0)
    assert grabber.state is GrabberState.STOPPED


def test_slow_consumer_only_ever_sees_the_newest_frame(image_dir: Path) -> None:
    grabber = FrameGrabber(open_source(parse_source(str(image_dir)), loop=True),
                           time.monotonic_ns, rate_hz=500.0).start()
    try:
        assert wait_for(lambda: grabber.captured >= 20)
        update = grabber.frames.get()
        assert update is not None and update.seq == update.value.index
        assert update.seq >= 20  # nothing waits in a queue: the slot holds one frame
    finally:
        grabber.stop()


def test_grabber_reconnects_to_a_restarted_stream(tcp_port: int) -> None:
    recorder = Recorder()
    server = MjpegServer(port=tcp_port).start()
    stop = threading.Event()
    current = {"server": server, "level": 60}

    def publisher() -> None:
        while not stop.is_set():
            srv = current["server"]
            if srv is not None:
                srv.publish(np.full((48, 64, 3), current["level"], np.uint8))
            time.sleep(0.02)

    feeder = threading.Thread(target=publisher, daemon=True)
    feeder.start()
    source = open_source(parse_source(server.url), options=CaptureOptions(timeout_s=2.0))
    grabber = FrameGrabber(source, time.monotonic_ns, backoff=Backoff(0.05, 0.2),
                           on_event=recorder).start()

    def level() -> float:
        update = grabber.frames.get()
        return -1.0 if update is None else float(update.value.image.mean())

    try:
        assert wait_for(lambda: abs(level() - 60) < 3)
        current["server"] = None
        server.close()
        assert wait_for(lambda: EventKind.LOST in recorder.kinds())
        current["level"] = 180
        current["server"] = MjpegServer(port=tcp_port).start()
        assert wait_for(lambda: abs(level() - 180) < 3, 20.0)
        assert recorder.kinds().count(EventKind.OPENED) >= 2
    finally:
        stop.set()
        feeder.join()
        grabber.stop(timeout_s=5.0)
        if current["server"] is not None:
            current["server"].close()

