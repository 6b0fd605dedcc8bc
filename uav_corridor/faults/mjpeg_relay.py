"""An MJPEG relay with camera faults: between the sim's video link and camera_node.

It reads the upstream `multipart/x-mixed-replace` stream (the sim's `MjpegServer`, or any
IP camera), and serves each JPEG again on its own `MjpegServer` (127.0.0.1, port 0 = free),
untouched unless a frame fault of its `FaultSchedule` is active at the frame's time on the
relay's clock: `freeze` (nothing is served: the stream stalls, as a hung camera does to an
MJPEG client), `repeat` (the last good frame again), `black` (a black frame), `blank` (a
corridor-less view: a featureless wall, the frame's mean colour plus sensor noise of
`BLANK_NOISE` grey levels). camera_node is pointed at `relay.url` by its `source`
parameter; nothing in the nodes changes. Upstream is (re)connected with a short back-off,
so the relay may start before the sim does.

The HTTP GET and the multipart reader are written here (a socket and a dozen lines): no
installed library parses an endless multipart stream part by part, and owning the socket
lets `close()` wake the reader at once.
"""

from __future__ import annotations

import collections
import contextlib
import socket
import threading
from collections.abc import Iterator
from types import TracebackType
from typing import BinaryIO
from urllib.parse import urlsplit

import cv2
import numpy as np

from uav_corridor.camera.mjpeg import MjpegServer, encode_jpeg
from uav_corridor.faults.schedule import Clock, FaultSchedule, WallClock
from uav_corridor.util.net import LOOPBACK

COUNTERS = ("received", "passed", "freeze", "repeat", "black", "blank", "upstream_connects",
            "upstream_errors")
#: grey levels (1 sigma) of the sensor noise on a blank frame
BLANK_NOISE = 2.0
#: a part larger than this is not a camera frame
MAX_PART_BYTES = 16 * 1024 * 1024
MAX_HEADER_BYTES = 4096
_RECONNECT_S = 0.2


class RelayError(ValueError):
    """An upstream stream that does not look like MJPEG."""


def read_parts(stream: BinaryIO) -> Iterator[bytes]:
    """The JPEG bodies of a multipart stream, one per part, until the stream ends.

    Each part: a `--boundary` line, headers with Content-Length, a blank line, the body.
    """
    while True:
        line = stream.readline(MAX_HEADER_BYTES)
        if not line:
            return
        if not line.startswith(b"--"):
            continue  # the CRLF after a body, or preamble
        length = -1
        for _ in range(100):
            header = stream.readline(MAX_HEADER_BYTES)
            if not header:
                return
            header = header.strip()
            if not header:
                break
            key, _, value = header.partition(b":")
            if key.strip().lower() == b"content-length":
                try:
                    length = int(value.strip())
                except ValueError:
                    raise RelayError(f"bad Content-Length {value!r}") from None
        else:
            raise RelayError("a part with more than 100 header lines")
        if not 0 < length <= MAX_PART_BYTES:
            raise RelayError(f"part without a usable Content-Length ({length})")
        body = stream.read(length)
        if len(body) < length:
            return
        yield body


class MjpegFaultRelay:
    """`MjpegFaultRelay(upstream_url, schedule, clock).start()`, then give camera_node
    `relay.url`; `close()` to stop."""

    def __init__(self, upstream_url: str, schedule: FaultSchedule | None = None,
                 clock: Clock | None = None, host: str = LOOPBACK, port: int = 0,
                 jpeg_quality: int = 85, seed: int = 0, timeout_s: float = 5.0) -> None:
        parts = urlsplit(upstream_url)
        if parts.scheme != "http" or not parts.hostname:
            raise RelayError(f"upstream must be an http:// URL, got {upstream_url!r}")
        self.upstream_url = upstream_url
        self._host, self._port = parts.hostname, parts.port or 80
        self._path = (parts.path or "/") + (f"?{parts.query}" if parts.query else "")
        self.schedule = schedule if schedule is not None else FaultSchedule()
        self.clock: Clock = clock if clock is not None else WallClock()
        self.timeout_s = timeout_s
        self.server = MjpegServer(host, port, jpeg_quality)
        self.counters: collections.Counter = collections.Counter({k: 0 for k in COUNTERS})
        self.last_error = ""
        self._rng = np.random.default_rng(seed)
        self._last_good: bytes | None = None
        self._black: dict[tuple[int, ...], bytes] = {}
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._sock: socket.socket | None = None

    @property
    def url(self) -> str:
        return self.server.url

    def start(self) -> MjpegFaultRelay:
        if self._thread is None:
            self.server.start()
            self._thread = threading.Thread(target=self._run, name="mjpeg-relay", daemon=True)
            self._thread.start()
        return self

    def close(self) -> None:
        self._stop.set()
        sock = self._sock
        if sock is not None:  # wake the reader blocked on the upstream
            with contextlib.suppress(OSError):
                sock.shutdown(socket.SHUT_RDWR)
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        self.server.close()

    def __enter__(self) -> MjpegFaultRelay:
        return self.start()

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    # --- the relay thread ------------------------------------------------------------------

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                with socket.create_connection((self._host, self._port),
                                              timeout=self.timeout_s) as sock:
                    self._sock = sock
                    if self._stop.is_set():
                        return
                    with sock.makefile("rb") as stream:
                        self._open_stream(sock, stream)
                        self.counters["upstream_connects"] += 1
                        for jpeg in read_parts(stream):
                            if self._stop.is_set():
                                return
                            self._relay(jpeg)
            except (OSError, RelayError) as exc:
                self.counters["upstream_errors"] += 1
                self.last_error = f"{type(exc).__name__}: {exc}"
            finally:
                self._sock = None
            self._stop.wait(_RECONNECT_S)

    def _open_stream(self, sock: socket.socket, stream: BinaryIO) -> None:
        """Send the GET and read the response head; RelayError unless it is a 200."""
        sock.sendall(f"GET {self._path} HTTP/1.1\r\nHost: {self._host}:{self._port}\r\n"
                     f"Connection: close\r\n\r\n".encode("ascii"))
        status = stream.readline(MAX_HEADER_BYTES)
        fields = status.split(None, 2)
        if len(fields) < 2 or not fields[0].startswith(b"HTTP/") or fields[1] != b"200":
            raise RelayError(f"upstream answered {status[:80]!r}")
        for _ in range(100):
            if stream.readline(MAX_HEADER_BYTES) in (b"\r\n", b"\n", b""):
                return
        raise RelayError("upstream response head has more than 100 lines")

    def _relay(self, jpeg: bytes) -> None:
        self.counters["received"] += 1
        faults = [f for f in self.schedule.active(self.clock()) if f.is_frame_fault]
        if not faults:
            self._last_good = jpeg
            self.counters["passed"] += 1
            self.server.publish_jpeg(jpeg)
            return
        kind = faults[0].kind
        self.counters[kind] += 1
        if kind == "freeze":
            return
        if kind == "repeat":
            if self._last_good is not None:
                self.server.publish_jpeg(self._last_good)
            return
        image = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)
        if image is None:  # not decodable: serve nothing for it
            return
        if kind == "black":
            if image.shape not in self._black:  # encoded once per frame size
                self._black[image.shape] = encode_jpeg(np.zeros_like(image),
                                                       self.server.jpeg_quality)
            self.server.publish_jpeg(self._black[image.shape])
            return
        self.server.publish(blank_view(image, self._rng))


def blank_view(image: np.ndarray, rng: np.random.Generator,
               noise: float = BLANK_NOISE) -> np.ndarray:
    """A corridor-less view of the same size: the image's mean colour plus Gaussian noise
    (a featureless wall filling the view)."""
    mean = image.reshape(-1, image.shape[-1]).mean(axis=0) if image.ndim == 3 else image.mean()
    out = np.broadcast_to(mean, image.shape) + rng.normal(0.0, noise, image.shape)
    return np.clip(np.rint(out), 0, 255).astype(np.uint8)
