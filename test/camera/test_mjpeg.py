"""MJPEG-over-HTTP server: framing, snapshot, 404, newest-frame-only, OpenCV as a client."""

from __future__ import annotations

import http.client
import socket
import threading
import time
import urllib.error
import urllib.request
from collections.abc import Iterator

import cv2
import numpy as np
import pytest

from uav_corridor.camera.mjpeg import (
    BOUNDARY,
    MjpegError,
    MjpegServer,
    encode_jpeg,
    part_header,
)


def grey(value: int, shape: tuple[int, ...] = (240, 320, 3)) -> np.ndarray:
    return np.full(shape, value, np.uint8)


def decoded_level(data: bytes) -> float:
    image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    assert image is not None, "not a decodable JPEG"
    return float(image.mean())


@pytest.fixture
def server() -> Iterator[MjpegServer]:
    srv = MjpegServer(port=0, snapshot_wait_s=0.2).start()
    try:
        yield srv
    finally:
        srv.close()


def read_parts(response: http.client.HTTPResponse, count: int) -> list[bytes]:
    """Parse `count` multipart parts (boundary line, headers, Content-Length body)."""
    parts = []
    for _ in range(count):
        line = response.readline()
        while line in (b"\r\n", b"\n"):
            line = response.readline()
        assert line.strip() == f"--{BOUNDARY}".encode()
        headers = {}
        while (line := response.readline()) not in (b"\r\n", b"\n", b""):
            key, _, value = line.decode().partition(":")
            headers[key.strip().lower()] = value.strip()
        assert headers["content-type"] == "image/jpeg"
        parts.append(response.read(int(headers["content-length"])))
    return parts


@pytest.mark.parametrize(("image", "match"), [
    (np.zeros((4, 4), np.float32), "uint8"),
    (np.zeros((4, 4, 4), np.uint8), "HxWx3"),
    (np.zeros((0, 4, 3), np.uint8), "empty"),
    (np.zeros((2, 2, 2, 3), np.uint8), "HxWx3"),
])
def test_encode_rejects_unsupported_images(image: np.ndarray, match: str) -> None:
    with pytest.raises(MjpegError, match=match):
        encode_jpeg(image, 80)


@pytest.mark.parametrize("shape", [(48, 64), (48, 64, 3)])
def test_encode_round_trips_grey_and_colour(shape: tuple[int, ...]) -> None:
    assert decoded_level(encode_jpeg(grey(123, shape), 90)) == pytest.approx(123, abs=2)


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"jpeg_quality": 0}, "jpeg_quality"), ({"jpeg_quality": 101}, "jpeg_quality"),
    ({"port": 70000}, "port"),
])
def test_constructor_checks_arguments(kwargs: dict[str, int], match: str) -> None:
    with pytest.raises(MjpegError, match=match):
        MjpegServer(**kwargs)


def test_publish_jpeg_rejects_non_jpeg(server: MjpegServer) -> None:
    with pytest.raises(MjpegError, match="not a JPEG"):
        server.publish_jpeg(b"\x89PNG....")


def test_port_in_use_is_a_clear_error(server: MjpegServer) -> None:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        sock.listen()
        taken = sock.getsockname()[1]
        with pytest.raises(MjpegError, match=f"cannot listen on 127.0.0.1:{taken}"):
            MjpegServer(port=taken).start()


def test_binds_loopback_by_default_and_reports_urls(server: MjpegServer) -> None:
    assert server.host == "127.0.0.1"
    assert server.port > 0
    assert server.url == f"http://127.0.0.1:{server.port}/stream.mjpg"
    assert server.snapshot_url == f"http://127.0.0.1:{server.port}/snapshot.jpg"


def test_snapshot_serves_the_newest_frame(server: MjpegServer) -> None:
    server.publish(grey(40))
    server.publish(grey(200))
    with urllib.request.urlopen(server.snapshot_url, timeout=5) as response:
        assert response.headers["Content-Type"] == "image/jpeg"
        assert decoded_level(response.read()) == pytest.approx(200, abs=2)
    assert server.frames_published == 2


def test_snapshot_before_the_first_frame_is_503(server: MjpegServer) -> None:
    with pytest.raises(urllib.error.HTTPError) as info:
        urllib.request.urlopen(server.snapshot_url, timeout=5)
    assert info.value.code == 503


@pytest.mark.parametrize("path", ["/", "/stream", "/video.mjpg", "/snapshot.png"])
def test_other_paths_are_404(server: MjpegServer, path: str) -> None:
    with pytest.raises(urllib.error.HTTPError) as info:
        urllib.request.urlopen(f"http://127.0.0.1:{server.port}{path}", timeout=5)
    assert info.value.code == 404


def test_stream_is_multipart_and_every_client_gets_the_frames(server: MjpegServer) -> None:
    conns = [http.client.HTTPConnection("127.0.0.1", server.port, timeout=5) for _ in range(2)]
    responses = []
    for conn in conns:
        conn.request("GET", "/stream.mjpg?client=1")
        responses.append(conn.getresponse())
    for response in responses:
        assert response.status == 200
        content_type = response.headers["Content-Type"]
        assert content_type == f"multipart/x-mixed-replace; boundary={BOUNDARY}"
    assert server.clients == 2
    levels = []
    for value in (30, 220):
        server.publish(grey(value))
        levels.append([decoded_level(read_parts(r, 1)[0]) for r in responses])
    assert np.allclose(levels, [[30, 30], [220, 220]], atol=2)
    for conn in conns:
        conn.close()


def test_part_header_announces_the_length() -> None:
    assert part_header(1234) == (b"--frame\r\nContent-Type: image/jpeg\r\n"
                                 b"Content-Length: 1234\r\n\r\n")


def test_close_ends_open_streams_and_frees_the_port() -> None:
    server = MjpegServer(port=0).start()
    port = server.port
    server.publish(grey(90))
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=5)
    conn.request("GET", "/stream.mjpg")
    response = conn.getresponse()
    read_parts(response, 1)
    server.close()
    assert not server.running
    assert response.read() in (b"", b"\r\n")  # EOF, never a hang
    conn.close()
    again = MjpegServer(port=port).start()  # the same port can be bound again
    try:
        assert again.port == port
    finally:
        again.close()


def test_opencv_videocapture_reads_the_stream(server: MjpegServer) -> None:
    stop = threading.Event()

    def publisher() -> None:
        while not stop.is_set():
            server.publish(grey(170))
            time.sleep(1 / 30)

    thread = threading.Thread(target=publisher, daemon=True)
    thread.start()
    capture = cv2.VideoCapture(server.url, cv2.CAP_FFMPEG)
    try:
        assert capture.isOpened()
        ok, frame = capture.read()
        assert ok
        assert frame.shape == (240, 320, 3)
        assert float(frame.mean()) == pytest.approx(170, abs=2)
    finally:
        capture.release()
        stop.set()
        thread.join()
