"""A UDP fault proxy: datagrams from a client to a target (and the target's replies back)
through one thread per link, with the faults of a `FaultSchedule` applied on the way.

Placed between the sim and the ground station by configuration only: the sim sends its
Vicon stream to the proxy's port and mocap_bridge listens where the proxy forwards to;
radio_bridge sends its DSM2 frames / MAVLink to the proxy, which forwards them to the sim's
receiver and forwards the sim's MAVLink telemetry back to whoever sent last. Both sockets
bind to 127.0.0.1 (the target socket is `connect()`ed: it hears only the target), so the
receivers' sender allow-lists (127.0.0.1) still hold.

Faults are decided per datagram with one seeded `random.Random` per link and direction: the
same seed and the same datagram sequence give the same drops and flips. Counters (per
direction, e.g. `forward lost`): received, forwarded, blackout, lost, corrupted,
truncated, duplicated, reordered, send_errors. No installed library proxies UDP with
faults; this is small enough to write here (selectors + sockets).
"""

from __future__ import annotations

import collections
import random
import selectors
import socket
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from types import TracebackType

from uav_corridor.faults.schedule import Clock, Fault, FaultSchedule, WallClock
from uav_corridor.protocols import vicon
from uav_corridor.util.net import LOOPBACK

COUNTERS = ("received", "forwarded", "blackout", "lost", "corrupted", "truncated",
            "duplicated", "reordered", "send_errors")
RECV_BYTES = 65535
#: a datagram held back for reordering is sent at the latest this long after it came
MAX_HOLD_S = 0.1
_POLL_S = 0.02

Tap = Callable[[bytes], None]


class ProxyError(OSError):
    """A proxy link that cannot bind its port."""


@dataclass(frozen=True)
class LinkConfig:
    """One proxied link: clients send to listen_host:listen_port, the proxy forwards to
    target_host:target_port."""

    name: str
    target_port: int
    listen_port: int = 0  # 0: a free port (read it back from `UdpFaultLink.port`)
    listen_host: str = LOOPBACK
    target_host: str = LOOPBACK
    seed: int = 0


def flip_bytes(data: bytes, flips: int, rng: random.Random) -> bytes:
    """`flips` distinct random bytes XOR-ed with random non-zero values (all, if shorter)."""
    if not data:
        return data
    out = bytearray(data)
    for i in rng.sample(range(len(out)), min(flips, len(out))):
        out[i] ^= rng.randrange(1, 256)
    return bytes(out)


def vicon_frame_tap(observe: Callable[[float], None], rate_hz: float) -> Tap:
    """A tap for the Vicon link: simulated time = frame_number / rate_hz (the sim numbers
    frame n as captured at n / rate_hz); datagrams too short for a header are ignored."""
    def tap(data: bytes) -> None:
        if len(data) >= vicon.HEADER.size:
            observe(vicon.HEADER.unpack_from(data, 0)[0] / rate_hz)
    return tap


@dataclass
class _Held:
    data: bytes
    remaining: int
    deadline_s: float


class _Direction:
    """Fault decisions and held datagrams for one direction of a link."""

    def __init__(self, name: str, seed: int, counters: collections.Counter) -> None:
        self.name = name
        self.rng = random.Random(f"{seed}/{name}")
        self.counters = counters
        self.held: list[_Held] = []

    def count(self, key: str, n: int = 1) -> None:
        self.counters[f"{self.name} {key}"] += n

    def apply(self, data: bytes, faults: Iterable[Fault]) -> tuple[list[bytes], bool]:
        """(datagrams to send now, whether this one is held back)."""
        copies, hold = 1, 0
        for fault in faults:
            kind = fault.kind
            if kind == "blackout":
                self.count("blackout")
                return [], False
            if self.rng.random() >= fault.probability:
                continue
            if kind == "loss":
                self.count("lost")
                return [], False
            if kind == "corrupt":
                data = flip_bytes(data, fault.flips, self.rng)
                self.count("corrupted")
            elif kind == "truncate" and data:
                data = data[:self.rng.randrange(len(data))]
                self.count("truncated")
            elif kind == "duplicate":
                copies = 2
                self.count("duplicated")
            elif kind == "reorder":
                hold = max(hold, fault.hold)
        if hold:
            self.held.append(_Held(data, hold, time.monotonic() + MAX_HOLD_S))
            self.count("reordered")
            return [], True
        return [data] * copies, False

    def released(self, passed: int, now_s: float) -> list[bytes]:
        """Held datagrams due after `passed` more datagrams went by (or their deadline)."""
        out, keep = [], []
        for held in self.held:
            held.remaining -= passed
            (out if held.remaining <= 0 or now_s >= held.deadline_s else keep).append(held)
        self.held = keep
        return [h.data for h in out]


class UdpFaultLink:
    """One proxied link, its own thread; `start()`, then `port`; `close()` to stop."""

    def __init__(self, config: LinkConfig, schedule: FaultSchedule | None = None,
                 clock: Clock | None = None, tap: Tap | None = None) -> None:
        self.config = config
        self.schedule = schedule if schedule is not None else FaultSchedule()
        self.clock: Clock = clock if clock is not None else WallClock()
        self.tap = tap
        self.counters: collections.Counter = collections.Counter(
            {f"{d} {k}": 0 for d in ("forward", "reply") for k in COUNTERS})
        self._forward = _Direction("forward", config.seed, self.counters)
        self._reply = _Direction("reply", config.seed, self.counters)
        self._client: tuple[str, int] | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._listen = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._upstream = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._listen.bind((config.listen_host, config.listen_port))
            self._upstream.bind((config.listen_host, 0))
            self._upstream.connect((config.target_host, config.target_port))
        except OSError as exc:
            self._close_sockets()
            raise ProxyError(exc.errno, f"fault proxy {config.name}: cannot bind "
                             f"{config.listen_host}:{config.listen_port} or reach "
                             f"{config.target_host}:{config.target_port}: "
                             f"{exc.strerror or exc}") from None
        for sock in (self._listen, self._upstream):
            sock.setblocking(False)

    @property
    def port(self) -> int:
        """The port clients send to."""
        return int(self._listen.getsockname()[1])

    @property
    def address(self) -> str:
        return f"{self.config.listen_host}:{self.port}"

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def start(self) -> UdpFaultLink:
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name=f"proxy-{self.config.name}",
                                            daemon=True)
            self._thread.start()
        return self

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self._close_sockets()

    def _close_sockets(self) -> None:
        self._listen.close()
        self._upstream.close()

    def __enter__(self) -> UdpFaultLink:
        return self.start()

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    # --- the link thread -------------------------------------------------------------------

    def _run(self) -> None:
        with selectors.DefaultSelector() as sel:
            sel.register(self._listen, selectors.EVENT_READ, "forward")
            sel.register(self._upstream, selectors.EVENT_READ, "reply")
            while not self._stop.is_set():
                for key, _ in sel.select(_POLL_S):
                    self._drain(key.fileobj, key.data)  # type: ignore[arg-type]
                now = time.monotonic()
                for direction in (self._forward, self._reply):
                    if direction.held:
                        self._send(direction, direction.released(0, now))

    def _drain(self, sock: socket.socket, name: str) -> None:
        direction = self._forward if name == "forward" else self._reply
        for _ in range(256):
            try:
                data, addr = sock.recvfrom(RECV_BYTES)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:  # ICMP port unreachable from a target not up yet: keep going
                return
            direction.count("received")
            if name == "forward":
                self._client = addr
                if self.tap is not None:
                    self.tap(data)
            elif self._client is None:
                continue  # a reply before any client spoke: nowhere to send it
            faults = self.schedule.active(self.clock(), name)
            out, held = direction.apply(data, faults)
            self._send(direction, out)
            if not held and direction.held:
                self._send(direction, direction.released(1, time.monotonic()))

    def _send(self, direction: _Direction, datagrams: list[bytes]) -> None:
        for data in datagrams:
            try:
                if direction is self._forward:
                    self._upstream.send(data)
                else:
                    assert self._client is not None
                    self._listen.sendto(data, self._client)
            except OSError:  # the target is not up (yet): count it, keep the link running
                direction.count("send_errors")
                continue
            direction.count("forwarded")


class FaultProxy:
    """Several links started and stopped together, looked up by name."""

    def __init__(self, links: Iterable[UdpFaultLink] = ()) -> None:
        self.links: dict[str, UdpFaultLink] = {}
        for link in links:
            self.add(link)

    def add(self, link: UdpFaultLink) -> UdpFaultLink:
        if link.config.name in self.links:
            raise ValueError(f"two proxy links named {link.config.name!r}")
        self.links[link.config.name] = link
        return link

    def __getitem__(self, name: str) -> UdpFaultLink:
        return self.links[name]

    def start(self) -> FaultProxy:
        for link in self.links.values():
            link.start()
        return self

    def close(self) -> None:
        for link in self.links.values():
            link.close()

    def counters(self) -> dict[str, dict[str, int]]:
        return {name: dict(link.counters) for name, link in self.links.items()}

    def __enter__(self) -> FaultProxy:
        return self.start()

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()
