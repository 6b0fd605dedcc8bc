"""Byte links from the ground station to the vehicle's radio: UDP datagrams or a serial port.

URLs, in pymavlink's spelling: `udpout:HOST:PORT` (send to HOST:PORT from an ephemeral
port, read the replies), `udpin:HOST:PORT` (bind HOST:PORT, reply to whoever spoke last),
`serial:DEVICE:BAUD` (raw 8N1). pyserial is not installed, so the serial port is set up
with the standard library's termios here.
"""

from __future__ import annotations

import os
import select
import socket
import termios
from dataclasses import dataclass
from typing import ClassVar, Protocol


class LinkError(OSError):
    """A link URL that cannot be opened or a device that went away."""


class Link(Protocol):
    def write(self, data: bytes) -> int: ...

    def read(self, timeout_s: float) -> bytes: ...

    def close(self) -> None: ...


@dataclass(frozen=True)
class LinkUrl:
    kind: str  # udpout | udpin | serial
    host_or_device: str
    port_or_baud: int

    @classmethod
    def parse(cls, url: str) -> LinkUrl:
        parts = url.split(":")
        if len(parts) != 3 or parts[0] not in ("udpout", "udpin", "serial"):
            raise LinkError(f"link URL '{url}' is not udpout:HOST:PORT, udpin:HOST:PORT "
                            f"or serial:DEVICE:BAUD")
        try:
            number = int(parts[2])
        except ValueError:
            raise LinkError(f"link URL '{url}': '{parts[2]}' is not a number") from None
        lowest = 0 if parts[0] == "udpin" else 1  # udpin:HOST:0 binds a free port
        if parts[0] != "serial" and not lowest <= number < 65536:
            raise LinkError(f"link URL '{url}': port {number} out of range")
        return cls(parts[0], parts[1], number)


class UdpLink:
    """One UDP socket: `write` sends one datagram, `read` returns one (or b"" on timeout).

    udpout connect()s the socket to the peer: the kernel binds it to the one local address
    that routes there and drops datagrams from anyone else. udpin answers the first host
    that speaks and from then on accepts datagrams from that host only (its port may change
    when the vehicle restarts); datagrams from other hosts are counted and dropped, so one
    stray datagram cannot redirect the setpoints and arming commands.
    """

    def __init__(self, url: LinkUrl) -> None:
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        self._peer: tuple[str, int] | None = None
        self._reply_to_sender = url.kind == "udpin"
        try:
            if url.kind == "udpin":
                self._sock.bind((url.host_or_device, url.port_or_baud))
            else:
                self._peer = (url.host_or_device, url.port_or_baud)
                self._sock.connect(self._peer)
        except OSError as exc:
            self._sock.close()
            raise LinkError(f"cannot open {url.kind}:{url.host_or_device}:"
                            f"{url.port_or_baud}: {exc}") from None
        self.datagrams_sent = 0
        self.datagrams_received = 0
        self.datagrams_rejected = 0

    @property
    def local_port(self) -> int:
        return self._sock.getsockname()[1]

    def write(self, data: bytes) -> int:
        if self._peer is None:
            return 0  # udpin: nobody has spoken yet
        try:
            n = self._sock.sendto(data, self._peer) if self._reply_to_sender \
                else self._sock.send(data)
        except OSError:  # ICMP port unreachable from an earlier datagram: keep sending
            return 0
        self.datagrams_sent += 1
        return n

    def read(self, timeout_s: float) -> bytes:
        ready, _, _ = select.select([self._sock], [], [], timeout_s)
        if not ready:
            return b""
        try:
            data, addr = self._sock.recvfrom(65535)
        except OSError:
            return b""
        if self._reply_to_sender:
            if self._peer is not None and addr[0] != self._peer[0]:
                self.datagrams_rejected += 1
                return b""
            self._peer = addr
        self.datagrams_received += 1
        return data

    def close(self) -> None:
        self._sock.close()


class SerialLink:
    """A raw 8N1 serial port (a transmitter module or a telemetry radio)."""

    _BAUDS: ClassVar[dict[int, int]] = {
        9600: termios.B9600, 19200: termios.B19200, 38400: termios.B38400,
        57600: termios.B57600, 115200: termios.B115200, 230400: termios.B230400}

    def __init__(self, url: LinkUrl) -> None:
        if url.port_or_baud not in self._BAUDS:
            raise LinkError(f"unsupported baud rate {url.port_or_baud} "
                            f"(one of {sorted(self._BAUDS)})")
        try:
            self._fd = os.open(url.host_or_device, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        except OSError as exc:
            raise LinkError(f"cannot open serial port {url.host_or_device}: {exc}") from None
        try:
            attrs = termios.tcgetattr(self._fd)
            speed = self._BAUDS[url.port_or_baud]
            attrs[0] = 0  # iflag: raw
            attrs[1] = 0  # oflag: raw
            attrs[2] = termios.CS8 | termios.CREAD | termios.CLOCAL  # 8N1, no flow control
            attrs[3] = 0  # lflag: raw
            attrs[4] = attrs[5] = speed
            termios.tcsetattr(self._fd, termios.TCSANOW, attrs)
        except termios.error as exc:
            os.close(self._fd)
            raise LinkError(f"{url.host_or_device} is not a serial port: {exc}") from None

    def write(self, data: bytes) -> int:
        try:
            return os.write(self._fd, data)
        except BlockingIOError:
            return 0  # output buffer full: drop this frame, the next one follows

    def read(self, timeout_s: float) -> bytes:
        ready, _, _ = select.select([self._fd], [], [], timeout_s)
        if not ready:
            return b""
        try:
            return os.read(self._fd, 4096)
        except BlockingIOError:
            return b""

    def close(self) -> None:
        os.close(self._fd)


def open_link(url: str) -> UdpLink | SerialLink:
    parsed = LinkUrl.parse(url)
    return SerialLink(parsed) if parsed.kind == "serial" else UdpLink(parsed)
