"""MJPEG over HTTP: the video link of the simulator and a test stream for camera_node.

`MjpegServer` serves the newest published frame to every client:

- `GET /stream.mjpg`: `multipart/x-mixed-replace` stream of JPEG parts, the format IP cameras
  and FPV video servers speak and that `cv2.VideoCapture("http://HOST:PORT/stream.mjpg")`
  (FFmpeg's mpjpeg demuxer) opens;
- `GET /snapshot.jpg`: the newest frame as one JPEG (503 until the first frame);
- anything else: 404.

Each frame is JPEG-encoded once, in the caller's thread, and shared by all clients. There is no
frame queue: a client thread that is still writing an old frame skips straight to the newest one
when it is done, so a slow viewer only lowers its own frame rate, never adds latency. The
standard library's threading HTTP server does the HTTP; only the multipart framing is written
here (no installed library serves MJPEG).
"""

from __future__ import annotations

import logging
import socket
import threading
from contextlib import suppress
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from types import TracebackType
from urllib.parse import urlsplit

import cv2
import numpy as np

from uav_corridor.util.latest import Latest
from uav_corridor.util.net import LOOPBACK

_LOG = logging.getLogger(__name__)

STREAM_PATH = "/stream.mjpg"
SNAPSHOT_PATH = "/snapshot.jpg"
BOUNDARY = "frame"


class MjpegError(ValueError):
    """An image that cannot be published, or a server that cannot listen."""


def encode_jpeg(image: np.ndarray, quality: int) -> bytes:
    """A BGR (HxWx3) or grey (HxW) uint8 image -> JPEG bytes."""
    arr = np.asarray(image)
    if arr.dtype != np.uint8 or not (arr.ndim == 2 or (arr.ndim == 3 and arr.shape[2] == 3)):
        raise MjpegError(f"expected an HxW or HxWx3 uint8 image, got {arr.shape} {arr.dtype}")
    if arr.size == 0:
        raise MjpegError(f"cannot encode an empty image {arr.shape}")
    ok, buf = cv2.imencode(".jpg", arr, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise MjpegError("JPEG encoding failed")
    return buf.tobytes()


def part_header(length: int) -> bytes:
    """The multipart header that precedes one JPEG of `length` bytes."""
    return (f"--{BOUNDARY}\r\nContent-Type: image/jpeg\r\n"
            f"Content-Length: {length}\r\n\r\n").encode("ascii")


class _Server(ThreadingHTTPServer):
    daemon_threads = True
    allow_reuse_address = True

    def __init__(self, address: tuple[str, int], store: Latest[bytes],
                 snapshot_wait_s: float) -> None:
        self.store = store
        self.snapshot_wait_s = snapshot_wait_s
        self.connections: set[socket.socket] = set()
        self.connections_lock = threading.Lock()
        super().__init__(address, _Handler)


class _Handler(BaseHTTPRequestHandler):
    server: _Server
    timeout = 10.0  # a client that stops reading for this long is dropped
    server_version = "uav_corridor-mjpeg/1"

    def setup(self) -> None:
        super().setup()
        with suppress(OSError):
            self.connection.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        with self.server.connections_lock:
            self.server.connections.add(self.connection)

    def finish(self) -> None:
        with self.server.connections_lock:
            self.server.connections.discard(self.connection)
        with suppress(OSError):
            super().finish()

    def do_GET(self) -> None:  # the http.server hook name
        path = urlsplit(self.path).path
        try:
            if path == STREAM_PATH:
                self._stream()
            elif path == SNAPSHOT_PATH:
                self._snapshot()
            else:
                self.send_error(404, "not found (try /stream.mjpg or /snapshot.jpg)")
        except (ConnectionError, TimeoutError, OSError) as exc:
            _LOG.debug("client %s gone: %s", self.client_address, exc)

    def _snapshot(self) -> None:
        store = self.server.store
        frame = store.get() or store.wait_newer(0, self.server.snapshot_wait_s)
        if frame is None:
            self.send_error(503, "no frame published yet")
            return
        self.send_response(200)
        self.send_header("Content-Type", "image/jpeg")
        self.send_header("Content-Length", str(len(frame.value)))
        self.send_header("Cache-Control", "no-cache, no-store")
        self.end_headers()
        self.wfile.write(frame.value)

    def _stream(self) -> None:
        self.send_response(200)
        self.send_header("Content-Type", f"multipart/x-mixed-replace; boundary={BOUNDARY}")
        self.send_header("Cache-Control", "no-cache, no-store")
        self.send_header("Pragma", "no-cache")
        self.send_header("Connection", "close")
        self.end_headers()
        for frame in self.server.store.updates():
            self.wfile.write(b"".join((part_header(len(frame.value)), frame.value, b"\r\n")))

    def log_message(self, format: str, *args: object) -> None:
        _LOG.debug("%s %s", self.client_address[0], format % args)


class MjpegServer:
    """An MJPEG-over-HTTP server of the newest published image.

    `MjpegServer(host, port, jpeg_quality).start()`, then `publish(bgr_image)` from any thread;
    clients open `url`. Port 0 picks a free port (read it back from `port` after `start`).
    Binds to 127.0.0.1 unless told otherwise. Usable as a context manager.
    """

    def __init__(self, host: str = LOOPBACK, port: int = 8090, jpeg_quality: int = 80,
                 snapshot_wait_s: float = 1.0) -> None:
        if not 1 <= int(jpeg_quality) <= 100:
            raise MjpegError(f"jpeg_quality must be in 1..100, got {jpeg_quality}")
        if not 0 <= int(port) <= 65535:
            raise MjpegError(f"port must be in 0..65535, got {port}")
        self.host = host
        self.jpeg_quality = int(jpeg_quality)
        self._port = int(port)
        self._snapshot_wait_s = snapshot_wait_s
        self._store: Latest[bytes] = Latest()
        self._server: _Server | None = None
        self._thread: threading.Thread | None = None

    # --- lifecycle -------------------------------------------------------------------------

    def start(self) -> MjpegServer:
        """Listen and serve in a background thread; raises MjpegError if it cannot listen."""
        if self._server is not None:
            return self
        if self._store.closed:  # restarted after close(): a fresh frame store
            self._store = Latest()
        try:
            self._server = _Server((self.host, self._port), self._store, self._snapshot_wait_s)
        except OSError as exc:
            raise MjpegError(f"cannot listen on {self.host}:{self._port}: "
                             f"{exc.strerror or exc}") from None
        self._port = int(self._server.server_address[1])
        self._thread = threading.Thread(target=self._server.serve_forever, kwargs={
            "poll_interval": 0.2}, name=f"mjpeg-{self._port}", daemon=True)
        self._thread.start()
        return self

    def close(self) -> None:
        """Stop serving, end every client stream and release the port."""
        self._store.close()
        server, self._server = self._server, None
        if server is None:
            return
        server.shutdown()
        with server.connections_lock:
            for conn in list(server.connections):
                with suppress(OSError):
                    conn.shutdown(socket.SHUT_RDWR)
        server.server_close()
        if self._thread is not None:
            self._thread.join(timeout=5.0)

    def __enter__(self) -> MjpegServer:
        return self.start()

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    # --- frames ----------------------------------------------------------------------------

    def publish(self, image: np.ndarray) -> int:
        """Encode a BGR or grey uint8 image once and serve it; returns its sequence number."""
        return self.publish_jpeg(encode_jpeg(image, self.jpeg_quality))

    def publish_jpeg(self, data: bytes) -> int:
        """Serve an already encoded JPEG; returns its sequence number."""
        if not data.startswith(b"\xff\xd8"):
            raise MjpegError("data is not a JPEG (no SOI marker)")
        return self._store.put(bytes(data))

    # --- introspection ---------------------------------------------------------------------

    @property
    def port(self) -> int:
        return self._port

    @property
    def url(self) -> str:
        """The stream URL, e.g. http://127.0.0.1:8090/stream.mjpg."""
        return f"http://{self.host}:{self._port}{STREAM_PATH}"

    @property
    def snapshot_url(self) -> str:
        return f"http://{self.host}:{self._port}{SNAPSHOT_PATH}"

    @property
    def frames_published(self) -> int:
        frame = self._store.get()
        return 0 if frame is None else frame.seq

    @property
    def clients(self) -> int:
        """Open client connections (stream viewers and snapshot requests in progress)."""
        if self._server is None:
            return 0
        with self._server.connections_lock:
            return len(self._server.connections)

    @property
    def running(self) -> bool:
        return self._server is not None
