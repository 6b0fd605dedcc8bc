"""The vehicle's radio receivers: UDP endpoints and the DSM2 receiver.

`UdpEndpoint` is a non-blocking UDP socket the simulation loop drains at its control rate
(no reader thread: the datagrams are handled in simulated time, between physics steps).
`DsmReceiver` decodes each datagram as one 16-byte Spektrum frame (the system byte gives the
format: 0x01 -> 10-bit, 0x12/0xA2/0xB2 -> 11-bit; frames with more than 7 channels come in
pairs and are merged), converts counts to microseconds the way the emulated firmware does
(`protocols.dsm.FIRMWARE_MAPPINGS`, PX4 by default) and pulse widths to a command with the
transmitter's stick model (`protocols.rc.StickMapping`). Anything malformed, truncated,
oversized or from a sender that is not allowed is counted and ignored.
"""

from __future__ import annotations

import collections
import errno
import select
import socket
from collections.abc import Iterable
from dataclasses import dataclass

from uav_corridor.common.command import AttitudeThrustCommand
from uav_corridor.protocols import dsm
from uav_corridor.protocols.rc import StickMapping

#: receive buffer: larger than any datagram we accept, so that oversized ones are seen whole
RECV_BYTES = 65535


@dataclass(frozen=True)
class RadioCommand:
    """A command as the flight controller receives it (stamp = simulated receive time)."""

    command: AttitudeThrustCommand
    source: str  # "dsm2" or "mavlink"
    yaw_rad: float | None = None  # absolute heading target (world ENU), MAVLink only


class RadioError(OSError):
    """A radio endpoint that cannot be opened."""


class UdpEndpoint:
    """A non-blocking UDP socket bound to `host:port` (port 0 picks a free port)."""

    def __init__(self, host: str, port: int) -> None:
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._sock.bind((host, port))
        except OSError as exc:
            self._sock.close()
            raise RadioError(exc.errno or errno.EADDRINUSE,
                             f"cannot bind UDP {host}:{port}: {exc.strerror or exc}") from None
        self._sock.setblocking(False)
        self.host = host

    @property
    def port(self) -> int:
        return int(self._sock.getsockname()[1])

    def fileno(self) -> int:
        return self._sock.fileno()

    @staticmethod
    def readable(endpoints: Iterable[UdpEndpoint]) -> list[UdpEndpoint]:
        """The endpoints with a datagram waiting (one select call, no blocking)."""
        ready, _, _ = select.select(list(endpoints), [], [], 0.0)
        return ready

    def drain(self, limit: int = 256) -> list[tuple[bytes, tuple[str, int]]]:
        """Every datagram waiting (up to `limit`), with its sender address."""
        out = []
        for _ in range(limit):
            try:
                data, addr = self._sock.recvfrom(RECV_BYTES)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:  # ICMP errors reported on the socket, or closed
                break
            out.append((data, addr))
        return out

    def send(self, data: bytes, addr: tuple[str, int]) -> bool:
        try:
            self._sock.sendto(data, addr)
        except OSError:
            return False
        return True

    def close(self) -> None:
        self._sock.close()


class PeerFilter:
    """Accept datagrams only from configured sender addresses (empty = any sender)."""

    def __init__(self, allowed: Iterable[str]) -> None:
        self.allowed = frozenset(allowed)

    def accepts(self, host: str) -> bool:
        return not self.allowed or host in self.allowed


class DsmReceiver:
    """Spektrum DSM2/DSMX frames (one per datagram) -> commands.

    Counters: `frames`, `commands`, `truncated`, `oversized`, `unknown_system`, `malformed`,
    `incomplete` (mapped channels not all received yet), `rejected_sender`.
    """

    COUNTERS = ("frames", "commands", "truncated", "oversized", "unknown_system",
                "malformed", "incomplete", "rejected_sender")

    def __init__(self, sticks: StickMapping, firmware: str = "px4",
                 allowed_senders: Iterable[str] = ("127.0.0.1",)) -> None:
        if firmware not in dsm.FIRMWARE_MAPPINGS:
            raise ValueError(f"unknown DSM firmware mapping {firmware!r} "
                             f"(known: {', '.join(dsm.FIRMWARE_MAPPINGS)})")
        self.sticks = sticks
        self.mapping = dsm.FIRMWARE_MAPPINGS[firmware]
        self.peers = PeerFilter(allowed_senders)
        self.counters: collections.Counter = collections.Counter({k: 0 for k in self.COUNTERS})
        self._channels_us: dict[int, float] = {}
        self._required = sticks.channels
        self.last_format: dsm.DsmFormat | None = None

    def reset(self) -> None:
        self._channels_us.clear()

    def feed(self, data: bytes, sender: str, t_s: float) -> RadioCommand | None:
        """One datagram -> a command, or None (counted) when it is not a usable frame."""
        if not self.peers.accepts(sender):
            self.counters["rejected_sender"] += 1
            return None
        if len(data) < dsm.FRAME_BYTES:
            self.counters["truncated"] += 1
            return None
        if len(data) > dsm.FRAME_BYTES:
            self.counters["oversized"] += 1
            return None
        fmt = dsm.DsmFormat.from_system(data[1])
        if fmt is None:
            self.counters["unknown_system"] += 1
            return None
        try:
            frame = dsm.decode_frame(data, fmt.bits)
        except dsm.DsmFrameError:
            self.counters["malformed"] += 1
            return None
        if not frame.channels:
            self.counters["malformed"] += 1
            return None
        self.counters["frames"] += 1
        self.last_format = fmt
        for channel, count in frame.channels.items():
            self._channels_us[channel] = self.mapping.to_us(count, fmt.bits)
        if not all(c in self._channels_us for c in self._required):
            self.counters["incomplete"] += 1
            return None
        try:
            cmd = self.sticks.us_to_command(self._channels_us, t_s)
        except (KeyError, ValueError):
            self.counters["malformed"] += 1
            return None
        self.counters["commands"] += 1
        return RadioCommand(cmd, "dsm2")
