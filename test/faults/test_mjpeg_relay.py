"""The MJPEG fault relay between a real MjpegServer (the sim's video link) and a client."""

from __future__ import annotations

import io
import select
import socket
import time
from collections.abc import Iterator

import cv2
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from uav_corridor.camera.mjpeg import MjpegServer, encode_jpeg
from uav_corridor.faults.mjpeg_relay import MjpegFaultRelay, RelayError, blank_view, read_parts
from uav_corridor.faults.schedule import Fault, FaultSchedule, SimClock
from uav_corridor.util.net import free_tcp_port
from uav_corridor.vision import FailureReason


def corridor_like(seed: int) -> np.ndarray:
    """A frame with strong edges (lines of random grey levels), 240x320."""
    rng = np.random.default_rng(seed)
    image = np.full((240, 320, 3), 90, np.uint8)
    for _ in range(12):
        p0 = tuple(int(v) for v in rng.integers(0, 320, 2))
        p1 = tuple(int(v) for v in rng.integers(0, 240, 2))
        cv2.line(image, p0, p1, tuple(int(c) for c in rng.integers(0, 255, 3)), 3)
    return image


class Viewer:
    """Reads a relay's stream in the test thread, one part at a time."""

    def __init__(self, url: str, timeout_s: float = 2.0) -> None:
        host, port = url.split("/")[2].split(":")
        self.sock = socket.create_connection((host, int(port)), timeout=timeout_s)
        self.sock.sendall(b"GET /stream.mjpg HTTP/1.1\r\nHost: relay\r\n\r\n")
        self.file = self.sock.makefile("rb")
        while self.file.readline() not in (b"\r\n", b""):  # the response head
            pass
        self.parts = read_parts(self.file)  # type: ignore[arg-type]

    def next(self) -> bytes | None:
        try:
            return next(self.parts)
        except StopIteration:
            return None

    def silent(self, quiet_s: float) -> bool:
        """Nothing more came within `quiet_s` (the stream stalled)."""
        return not select.select([self.sock], [], [], quiet_s)[0]

    def close(self) -> None:
        self.file.close()
        self.sock.close()


@pytest.fixture
def upstream() -> Iterator[MjpegServer]:
    server = MjpegServer(port=0).start()
    yield server
    server.close()


def wait_for(predicate: object, timeout_s: float = 5.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():  # type: ignore[operator]
            return True
        time.sleep(0.01)
    return False


def relayed(relay: MjpegFaultRelay, upstream: MjpegServer, frame: np.ndarray,
            viewer: Viewer) -> bytes | None:
    """Publish one frame upstream; what the viewer gets for it (None: nothing came)."""
    before = relay.counters["received"]
    upstream.publish(frame)
    assert wait_for(lambda: relay.counters["received"] > before)
    if relay.schedule.active(relay.clock()) and \
            relay.schedule.active(relay.clock())[0].kind == "freeze":
        return None
    return viewer.next()


@pytest.fixture
def relay(upstream: MjpegServer) -> Iterator[tuple[MjpegFaultRelay, SimClock, Viewer]]:
    clock = SimClock()
    clock.observe(0.0)
    relay = MjpegFaultRelay(upstream.url, FaultSchedule(), clock, seed=3).start()
    upstream.publish(corridor_like(0))
    assert wait_for(lambda: relay.counters["received"] >= 1), relay.last_error
    viewer = Viewer(relay.url)
    assert viewer.next() is not None  # the frame that was there when the viewer connected
    yield relay, clock, viewer
    viewer.close()
    relay.close()


def decode(data: bytes) -> np.ndarray:
    image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    assert image is not None
    return image


def test_frames_pass_byte_for_byte_without_faults(relay: tuple, upstream: MjpegServer
                                                  ) -> None:
    r, _, viewer = relay
    frame = corridor_like(1)
    assert relayed(r, upstream, frame, viewer) == encode_jpeg(frame, upstream.jpeg_quality)
    assert r.counters["passed"] >= 2 and r.url.startswith("http://127.0.0.1:")


def test_a_freeze_serves_nothing_and_the_stream_resumes_after_it(
        relay: tuple, upstream: MjpegServer) -> None:
    r, clock, viewer = relay
    r.schedule.add(Fault("freeze", 1.0, 1.0))
    clock.observe(1.5)
    for seed in range(3):
        relayed(r, upstream, corridor_like(seed), viewer)
    assert r.counters["freeze"] == 3
    assert viewer.silent(0.3)  # the stream stalled
    clock.observe(2.0)
    frame = corridor_like(9)
    assert relayed(r, upstream, frame, viewer) == encode_jpeg(frame, upstream.jpeg_quality)


def test_repeat_serves_the_last_good_frame_again(relay: tuple, upstream: MjpegServer) -> None:
    r, clock, viewer = relay
    good = corridor_like(4)
    assert relayed(r, upstream, good, viewer) is not None
    r.schedule.add(Fault("repeat", 1.0, 1.0))
    clock.observe(1.0)
    again = relayed(r, upstream, corridor_like(5), viewer)
    assert again == encode_jpeg(good, upstream.jpeg_quality)
    assert r.counters["repeat"] == 1


def test_black_frames_are_black_and_of_the_stream_size(relay: tuple,
                                                       upstream: MjpegServer) -> None:
    r, _, viewer = relay
    r.schedule.add(Fault("black", 0.0, 1.0))
    for seed in range(2):
        image = decode(relayed(r, upstream, corridor_like(seed), viewer))  # type: ignore[arg-type]
        assert image.shape == (240, 320, 3) and image.max() <= 8
    assert r.counters["black"] == 2


def test_a_blank_view_has_the_mean_colour_and_no_edges(relay: tuple,
                                                       upstream: MjpegServer) -> None:
    r, _, viewer = relay
    r.schedule.add(Fault("blank", 0.0, 1.0))
    frame = corridor_like(6)
    image = decode(relayed(r, upstream, frame, viewer))  # type: ignore[arg-type]
    assert np.abs(image.reshape(-1, 3).mean(0) - frame.reshape(-1, 3).mean(0)).max() < 2.0
    grey = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    assert cv2.Canny(grey, 50, 150).sum() == 0  # nothing a line detector could use
    assert cv2.Canny(cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY), 50, 150).sum() > 0


def test_the_vision_finds_no_corridor_in_black_or_blank_frames() -> None:
    from uav_corridor.common.camera_model import CameraModel
    from uav_corridor.util.paths import config_file
    from uav_corridor.vision.estimator import CorridorEstimator
    from uav_corridor.vision.synthetic import render_corridor

    model = CameraModel.load(config_file("camera.yaml"))
    estimator = CorridorEstimator(model)
    scene = render_corridor(model, y_m=0.2, noise="low").image
    assert estimator.estimate(scene).ok
    for image in (np.zeros_like(scene), blank_view(scene, np.random.default_rng(0))):
        result = estimator.estimate(image)
        assert not result.ok and result.reason is FailureReason.TOO_FEW_SEGMENTS


def test_the_relay_may_start_before_its_upstream() -> None:
    port = free_tcp_port()
    clock = SimClock()
    with MjpegFaultRelay(f"http://127.0.0.1:{port}/stream.mjpg", clock=clock) as relay:
        assert wait_for(lambda: relay.counters["upstream_errors"] >= 1)
        with MjpegServer(port=port) as late:
            assert wait_for(lambda: relay.counters["upstream_connects"] == 1)
            late.publish(corridor_like(2))
            assert wait_for(lambda: relay.counters["passed"] >= 1)


@pytest.mark.parametrize("url", ["rtsp://127.0.0.1/x", "/dev/video0", "http://"])
def test_only_http_upstreams_are_accepted(url: str) -> None:
    with pytest.raises(RelayError, match="upstream must be an http:// URL"):
        MjpegFaultRelay(url)


def multipart(bodies: list[bytes]) -> bytes:
    return b"".join(b"--frame\r\nContent-Type: image/jpeg\r\nContent-Length: %d\r\n\r\n%s\r\n"
                    % (len(b), b) for b in bodies)


def test_read_parts_yields_each_body_and_stops_at_a_cut_one() -> None:
    stream = multipart([b"\xff\xd8one", b"\xff\xd8two!"])
    assert list(read_parts(io.BytesIO(stream))) == [b"\xff\xd8one", b"\xff\xd8two!"]
    assert list(read_parts(io.BytesIO(stream[:-5]))) == [b"\xff\xd8one"]


@pytest.mark.parametrize("header, match", [(b"Content-Length: x1", "bad Content-Length"),
                                           (b"Content-Type: image/jpeg", "usable Content")])
def test_read_parts_refuses_parts_without_a_length(header: bytes, match: str) -> None:
    with pytest.raises(RelayError, match=match):
        list(read_parts(io.BytesIO(b"--frame\r\n" + header + b"\r\n\r\nabc")))


@settings(max_examples=300, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.binary(max_size=40), max_size=4), st.binary(max_size=200),
       st.integers(0, 400))
def test_read_parts_never_fails_but_with_relay_error(bodies: list[bytes], garbage: bytes,
                                                    cut: int) -> None:
    stream = multipart(bodies)
    data = stream[:cut] + garbage + stream[cut:]
    try:
        for body in read_parts(io.BytesIO(data)):
            assert isinstance(body, bytes) and 0 < len(body) <= len(data)
    except RelayError:
        pass
