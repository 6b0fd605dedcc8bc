"""Vicon datagram in -> radio frame out, timed on the wire (`uav-corridor bench station`).

Two timing relays in a process of their own sit on the graph's wires: the sim's Vicon
stream -> mocap_bridge, and radio_bridge's MAVLink -> the sim (the vehicle's replies go back
through it). The Vicon relay records when it hands each frame to mocap_bridge's socket
(just before the send), the MAVLink relay when each datagram reached it (the kernel's
receive timestamp, SO_TIMESTAMPNS): the relays' own scheduling is outside the figure.
After the flight `latencies_ms` matches them: a SET_ATTITUDE_TARGET's thrust is found among
the recorded commands (/cmd/attitude_thrust in the bag, in order), whose stamp is the
odometry's, which is the pose's, which is Vicon frame n's time (`stamp_mode: frame_number`,
n = stamp x rate); the latency of frame n is the first radio frame carrying a command
computed from it, less the datagram's hand-over. DSM2 frames leave on the radio's own 11 ms
timer and carry no stamp, so only MAVLink is timed.
"""

from __future__ import annotations

import bisect
import multiprocessing
import multiprocessing.connection
import struct
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

#: Linux's SO_TIMESTAMPNS (= SCM_TIMESTAMPNS), which Python's socket module does not name
SO_TIMESTAMPNS = 35
#: commands apart within which a repeated thrust makes a frame's match ambiguous
AMBIGUOUS_SPAN = 400


@dataclass(frozen=True)
class WireRecord:
    vicon: list[tuple[float, int]]  # (handed to mocap_bridge's socket, monotonic s; frame)
    radio: list[tuple[float, bytes]]  # (reached this host's socket, monotonic s; datagram)


def _relay(name: str, target_port: int, on_forward: Any, stop: Any, ready: Any) -> None:
    """Forward datagrams from whoever sends to `listen` to 127.0.0.1:target_port, and the
    target's replies back to the last sender; `on_forward(data, kernel_rx_s, send_s)` for
    each forwarded one (kernel receive time from SO_TIMESTAMPNS, the monotonic time just
    before the send). Hand-written: the fault proxy has no kernel timestamps."""
    import selectors
    import socket

    listen = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    listen.bind(("127.0.0.1", 0))
    listen.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)
    upstream = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    upstream.bind(("127.0.0.1", 0))
    upstream.connect(("127.0.0.1", target_port))
    ready[name] = listen.getsockname()[1]
    client = None
    offset = time.time() - time.monotonic()  # the kernel stamps on CLOCK_REALTIME
    with selectors.DefaultSelector() as sel:
        sel.register(listen, selectors.EVENT_READ, "forward")
        sel.register(upstream, selectors.EVENT_READ, "reply")
        while not stop.is_set():
            for key, _ in sel.select(0.1):
                try:
                    if key.data == "forward":
                        data, ancillary, _flags, client = listen.recvmsg(65535, 64)
                        rx_s = _kernel_time(ancillary, socket) - offset
                        send_s = time.monotonic()
                        upstream.send(data)
                        on_forward(data, rx_s, send_s)
                    elif client is not None:
                        listen.sendto(upstream.recv(65535), client)
                except OSError:  # a peer not up yet (ICMP unreachable): keep relaying
                    continue
    listen.close()
    upstream.close()


def _kernel_time(ancillary: list, socket: Any) -> float:
    for level, kind, data in ancillary:
        if level == socket.SOL_SOCKET and kind == SO_TIMESTAMPNS:
            sec, nsec = struct.unpack("qq", data[:16])
            return sec + nsec * 1e-9
    return time.time()


def _serve(conn: multiprocessing.connection.Connection, vicon_target: int,
           mavlink_target: int) -> None:
    import threading

    vicon: list[tuple[float, int]] = []
    radio: list[tuple[float, bytes]] = []
    stop, ready = threading.Event(), {}

    def on_vicon(data: bytes, _rx_s: float, send_s: float) -> None:
        if len(data) >= 4:  # the time it was handed to mocap_bridge
            vicon.append((send_s, struct.unpack_from("<I", data)[0]))

    def on_radio(data: bytes, rx_s: float, _send_s: float) -> None:
        radio.append((rx_s, data))  # the time radio_bridge's frame reached this host

    threads = [threading.Thread(target=_relay, args=("vicon", vicon_target, on_vicon, stop,
                                                     ready), daemon=True),
               threading.Thread(target=_relay, args=("mavlink", mavlink_target, on_radio, stop,
                                                     ready), daemon=True)]
    for thread in threads:
        thread.start()
    while len(ready) < 2:
        time.sleep(0.01)
    conn.send([ready["vicon"], ready["mavlink"]])
    conn.recv()  # "stop"
    stop.set()
    for thread in threads:
        thread.join(2.0)
    conn.send(WireRecord(vicon, radio))


class WireProbe:
    """The two timing proxies; `ports` are where the sim's Vicon and radio_bridge's MAVLink
    must be sent instead of their targets."""

    def __init__(self, vicon_target_port: int, mavlink_target_port: int) -> None:
        context = multiprocessing.get_context("spawn")  # never fork a process running rclpy
        self._conn, child = context.Pipe()
        self._proc = context.Process(target=_serve, args=(child, vicon_target_port,
                                                          mavlink_target_port),
                                     name="station-wire", daemon=True)
        self._proc.start()
        if not self._conn.poll(30.0):
            self._proc.kill()
            raise RuntimeError("the wire probe did not start")
        self.vicon_port, self.mavlink_port = self._conn.recv()

    def stop(self) -> WireRecord:
        try:
            self._conn.send("stop")
            if not self._conn.poll(30.0):
                raise RuntimeError("the wire probe did not answer")
            return self._conn.recv()
        finally:
            self._proc.join(5.0)
            if self._proc.is_alive():
                self._proc.kill()


def radio_thrusts(radio: Iterable[tuple[float, bytes]]) -> list[tuple[float, float]]:
    """(arrival s, thrust) of every SET_ATTITUDE_TARGET in the MAVLink datagrams."""
    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    parser = mavlink.MAVLink(None)
    out = []
    for t, data in radio:
        try:
            messages = parser.parse_buffer(data) or []
        except mavlink.MAVError:
            continue
        out += [(t, float(m.thrust)) for m in messages if m.get_type() == "SET_ATTITUDE_TARGET"]
    return out


def bag_commands(bag: Path) -> list[tuple[float, float]]:
    """(stamp s, thrust) of every /cmd/attitude_thrust in the bag, in recorded order."""
    from uav_corridor.bag.reader import read_messages
    from uav_corridor.ros import topics
    from uav_corridor.ros.conversions.stamps import stamp_to_s

    return [(stamp_to_s(msg.header.stamp), float(msg.axes[3]))
            for _topic, msg, _t in read_messages(bag, ["/" + topics.COMMAND])
            if len(msg.axes) >= 4]


def latencies_ms(record: WireRecord, commands: Sequence[tuple[float, float]],
                 window_s: tuple[float, float] = (-np.inf, np.inf),
                 frame_rate_hz: float = 100.0) -> tuple[np.ndarray, dict[str, int]]:
    """Per Vicon frame arriving within `window_s` (monotonic): the first radio frame
    carrying a command computed from it, less the datagram's arrival [ms]; and counts.

    Radio frames and recorded commands come in the same order (one publisher, a reliable
    topic; the radio skips some by its rate limit, the bag starts a little later), so a
    frame is the first command after the previous match with its thrust (float32, exact).
    A thrust that another command after it repeats within AMBIGUOUS_SPAN (the idle thrust
    on the ground) is ambiguous and skipped.
    """
    arrivals: dict[int, float] = {}
    for t, n in record.vicon:
        if window_s[0] <= t <= window_s[1]:
            arrivals.setdefault(n, t)
    by_thrust: dict[float, list[int]] = {}
    for index, (_stamp, thrust) in enumerate(commands):
        by_thrust.setdefault(float(np.float32(thrust)), []).append(index)
    first_out: dict[int, float] = {}
    counts = {"vicon frames": len(arrivals), "radio frames": 0, "unmatched": 0,
              "ambiguous": 0}
    last = -1
    for t, thrust in radio_thrusts(record.radio):
        counts["radio frames"] += 1
        indices = by_thrust.get(float(np.float32(thrust)), [])
        k = bisect.bisect_right(indices, last)
        if k >= len(indices):
            counts["unmatched"] += 1
            continue
        if k + 1 < len(indices) and indices[k + 1] - indices[k] <= AMBIGUOUS_SPAN:
            counts["ambiguous"] += 1
            continue
        last = indices[k]
        stamp = commands[last][0] * frame_rate_hz
        n = round(stamp)
        if abs(stamp - n) < 1e-6 and n in arrivals:
            first_out.setdefault(n, t)
    lat = np.array([(first_out[n] - arrivals[n]) * 1e3 for n in sorted(first_out)
                    if first_out[n] >= arrivals[n]])
    counts["frames timed"] = len(lat)
    return lat, counts


def summary(lat: np.ndarray) -> dict[str, Any]:
    if not len(lat):
        return {"p50_ms": float("nan"), "p99_ms": float("nan"), "n": 0}
    p50, p99 = np.percentile(lat, [50, 99])
    return {"p50_ms": float(p50), "p99_ms": float(p99), "n": len(lat)}
