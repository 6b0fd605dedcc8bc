"""The MOCA room's Vicon system: the vehicle's true pose -> Vicon Tracker UDP object stream.

At each Vicon frame (rate_hz, on the physics grid) the true pose is captured with Gaussian
noise (position per axis; rotation as a small random body-frame rotation vector), packed with
`protocols.vicon` (translation in mm, Euler XYZ with R = Rx Ry Rz) and queued to be sent
`latency_s` (+ uniform jitter, never reordering) later in simulated time. Frame number
n is the frame captured at simulated time n / rate_hz. A dropped frame is never sent (its
number is missing from the stream); an occluded frame (random occlusion bursts, the body
outside `capture_volume_*`, or outside the room's capture volume `coverage`, see
`sim.world.capture_volume`) is sent with all six values zero, as Tracker does.
"""

from __future__ import annotations

import collections
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from uav_corridor.protocols import vicon
from uav_corridor.sim.fastmath import quat_from_rotvec, quat_mul
from uav_corridor.util.config import param


@dataclass(frozen=True)
class ViconConfig:
    enabled: bool = param(True, "send the Vicon object stream")
    host: str = param("127.0.0.1", "destination address of the stream")
    port: int = param(51001, "destination UDP port (Vicon Tracker's default)", min=1,
                      max=65535)
    rate_hz: float = param(100.0, "frame rate (must divide physics_rate_hz)", min=1.0,
                           max=1000.0, unit="Hz")
    object_name: str = param("uav", "name of the tracked object in the stream")
    position_noise_m: float = param(0.0005, "position noise standard deviation per axis",
                                    min=0.0, max=1.0, unit="m")
    rotation_noise_rad: float = param(0.002, "rotation noise standard deviation per axis",
                                      min=0.0, max=1.0, unit="rad")
    latency_s: float = param(0.004, "capture -> send latency", min=0.0, max=1.0, unit="s")
    latency_jitter_s: float = param(0.0, "extra uniform latency 0..jitter (no reordering)",
                                    min=0.0, max=1.0, unit="s")
    drop_probability: float = param(0.0, "probability that a frame is never sent", min=0.0,
                                    max=1.0)
    occlusion_probability: float = param(0.0, "per-frame probability that an occlusion "
                                         "starts", min=0.0, max=1.0)
    occlusion_duration_s: float = param(0.1, "length of an occlusion", min=0.0, max=10.0,
                                        unit="s")
    capture_volume_min_m: tuple[float, ...] = param(
        (), "capture volume corner min x y z (world); empty = tracked everywhere", unit="m")
    capture_volume_max_m: tuple[float, ...] = param(
        (), "capture volume corner max x y z (world); empty = tracked everywhere", unit="m")
    pad_to_bytes: int = param(1024, "pad each datagram with zeros to this size as Tracker "
                              "does (0 = no padding)", min=0, max=65507)

    def __post_init__(self) -> None:
        lo, hi = self.capture_volume_min_m, self.capture_volume_max_m
        if len(lo) != len(hi) or len(lo) not in (0, 3):
            raise ValueError("capture_volume_min_m and capture_volume_max_m must both be "
                             "empty or have 3 values")
        if lo and not all(a < b for a, b in zip(lo, hi, strict=True)):
            raise ValueError("capture_volume_max_m must exceed capture_volume_min_m")


@dataclass(frozen=True)
class ViconFrame:
    """One captured frame and what became of it."""

    frame_number: int
    capture_s: float
    send_s: float
    data: bytes
    occluded: bool
    dropped: bool


class ViconEmitter:
    """Captures frames and hands out the datagrams that are due (no socket here)."""

    def __init__(self, config: ViconConfig, rng: np.random.Generator,
                 coverage: Callable[[tuple[float, float, float]], bool] | None = None) -> None:
        """`coverage(position)`: whether the cameras see the body there (None: everywhere),
        e.g. `sim.world.CaptureVolume.contains`."""
        self.config = config
        self.rng = rng
        self.coverage = coverage
        self._queue: collections.deque[ViconFrame] = collections.deque()
        self._occluded_until_s = -math.inf
        self._last_send_s = -math.inf
        self.counters: collections.Counter = collections.Counter(
            {"frames": 0, "sent": 0, "dropped": 0, "occluded": 0, "send_errors": 0})

    def reset(self, rng: np.random.Generator) -> None:
        self.rng = rng
        self._occluded_until_s = -math.inf

    def _visible(self, t_s: float, position_m: tuple[float, float, float]) -> bool:
        c = self.config
        if t_s < self._occluded_until_s:
            return False
        if c.occlusion_probability > 0 and self.rng.random() < c.occlusion_probability:
            self._occluded_until_s = t_s + c.occlusion_duration_s
            return False
        lo, hi = c.capture_volume_min_m, c.capture_volume_max_m
        inside = (not lo or all(a <= v <= b for a, v, b in zip(lo, position_m, hi, strict=True))) \
            and (self.coverage is None or self.coverage(position_m))
        if not inside:
            self.counters["out_of_volume"] += 1
        return inside

    def capture(self, t_s: float, position_m: tuple[float, float, float],
                orientation_xyzw: tuple[float, float, float, float]) -> ViconFrame:
        """Capture the true pose (world frame) at simulated time `t_s`."""
        c = self.config
        frame_number = round(t_s * c.rate_hz)
        dropped = c.drop_probability > 0 and self.rng.random() < c.drop_probability
        visible = self._visible(t_s, position_m)
        if visible:
            noise = self.rng.normal(0.0, 1.0, 6)
            noisy_p = np.asarray(position_m, float) + noise[:3] * c.position_noise_m
            noisy_q = quat_mul(orientation_xyzw, quat_from_rotvec(
                tuple(float(v) for v in noise[3:] * c.rotation_noise_rad)))
            obj = vicon.ViconObject.from_pose(c.object_name, noisy_p, noisy_q)
        else:
            obj = vicon.ViconObject.occluded_object(c.object_name)
        data = vicon.encode(vicon.ViconPacket(frame_number, (obj,)), c.pad_to_bytes)
        jitter = self.rng.random() * c.latency_jitter_s if c.latency_jitter_s > 0 else 0.0
        send_s = max(t_s + c.latency_s + jitter, self._last_send_s)
        frame = ViconFrame(frame_number, t_s, send_s, data, not visible, dropped)
        self.counters["frames"] += 1
        if not visible:
            self.counters["occluded"] += 1
        if dropped:
            self.counters["dropped"] += 1
        else:
            self._last_send_s = send_s
            self._queue.append(frame)
        return frame

    @property
    def next_send_s(self) -> float:
        """When the next queued frame is due (inf when none is queued)."""
        return self._queue[0].send_s if self._queue else math.inf

    def due(self, t_s: float) -> list[ViconFrame]:
        """Frames whose send time has come (in capture order)."""
        out = []
        queue = self._queue
        while queue and queue[0].send_s <= t_s + 1e-9:
            out.append(queue.popleft())
        if out:
            self.counters["sent"] += len(out)
        return out
