"""Replay recorded mocap poses as a live Vicon UDP object stream, with the recorded timing.

Each pose of a EuRoC `vicon0/data.csv` (or any `PoseSeries`) becomes one datagram of the
Vicon Tracker object stream (`protocols.vicon.encode`: mm, Euler XYZ), sent at the recorded
time offsets (divided by `speed`), with frame numbers counting up from `first_frame` (and
on across loops, as a Tracker that keeps running would). Fed to mocap_bridge it gives the
velocity_observer a real flight's noise, jitter and dynamics (`uav-corridor replay-mocap`).
"""

from __future__ import annotations

import math
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from uav_corridor.estimation.euroc import PoseSeries
from uav_corridor.protocols import vicon
from uav_corridor.util.health import Window


@dataclass(frozen=True)
class ReplayConfig:
    object_name: str = "uav"
    speed: float = 1.0  # 2.0 plays twice as fast
    loop: bool = False
    first_frame: int = 1
    pad_to: int = 0  # > 0: pad datagrams with zeros to this size, as Tracker does

    def __post_init__(self) -> None:
        if not (math.isfinite(self.speed) and self.speed > 0):
            raise ValueError(f"speed must be positive, got {self.speed}")
        if not 0 <= self.first_frame < 2**32:
            raise ValueError(f"first_frame {self.first_frame} does not fit in uint32")


@dataclass(frozen=True)
class ReplayStats:
    sent: int
    loops: int
    duration_s: float
    late_p50_ms: float
    late_p99_ms: float


def datagram(series: PoseSeries, index: int, frame_number: int, object_name: str,
             pad_to: int = 0) -> bytes:
    """The datagram of sample `index`."""
    obj = vicon.ViconObject.from_pose(object_name, series.position_m[index],
                                      series.orientation_xyzw[index])
    return vicon.encode(vicon.ViconPacket(frame_number % 2**32, (obj,)), pad_to=pad_to)


def send_offsets_s(series: PoseSeries, speed: float = 1.0) -> np.ndarray:
    """When each sample is sent, relative to the first (recorded offsets / speed)."""
    return (series.t_ns - series.t_ns[0]) * 1e-9 / speed


class ViconReplayer:
    """Sends a PoseSeries to host:port; `run()` blocks until done or `stop` is set."""

    def __init__(self, series: PoseSeries, host: str = "127.0.0.1", port: int = 51001,
                 config: ReplayConfig | None = None) -> None:
        if len(series) < 2:
            raise ValueError("a replay needs at least two poses")
        self.series = series
        self.target = (host, port)
        self.config = config or ReplayConfig()
        self.stop = threading.Event()
        self._offsets = send_offsets_s(series, self.config.speed)
        step = float(np.median(np.diff(self._offsets)))
        self._loop_period_s = float(self._offsets[-1]) + step

    def run(self, on_sent: Callable[[int, float], None] | None = None,
            clock: Callable[[], float] = time.monotonic) -> ReplayStats:
        """Send with the recorded timing; `on_sent(index, time.time())` after each datagram
        (a log that maps receive stamps back to the recording)."""
        cfg = self.config
        late = Window(100_000)
        sent = loops = 0
        n = len(self.series)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            start = clock()
            while not self.stop.is_set():
                base = start + loops * self._loop_period_s
                for i in range(n):
                    target = base + self._offsets[i]
                    delay = target - clock()
                    if self.stop.is_set() or (delay > 0 and self.stop.wait(delay)):
                        break
                    data = datagram(self.series, i, cfg.first_frame + loops * n + i,
                                    cfg.object_name, cfg.pad_to)
                    sock.sendto(data, self.target)
                    late.add((clock() - target) * 1e3)
                    sent += 1
                    if on_sent is not None:
                        on_sent(i, time.time())
                else:
                    loops += 1
                    if cfg.loop:
                        continue
                break
            duration = clock() - start
        return ReplayStats(sent, loops, duration, late.percentile(50), late.percentile(99))
