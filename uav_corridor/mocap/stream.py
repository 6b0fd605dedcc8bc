"""Turn Vicon UDP datagrams into world-frame poses, the way a real mocap stream must be read.

Handles what real mocap does: occluded objects (Vicon zeroes them) produce no pose, duplicate
and out-of-order frame numbers are dropped, a Tracker restart (frame numbers far back) is
accepted and counted, datagrams from senders outside the allow-list and malformed datagrams
are counted and dropped. Poses are mapped from the Vicon world to the ROS world (REP-103
ENU) by a fixed rotation and offset (identity by default: the lab's Vicon world is z-up).
"""

from __future__ import annotations

import collections
import re
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from uav_corridor.common.measurements import PoseMeasurement
from uav_corridor.protocols import vicon
from uav_corridor.util.config import param
from uav_corridor.util.health import RateMeter, Window

#: A frame number this far behind the last one means Tracker restarted, not reordering.
RESTART_GAP_FRAMES = 1000


@dataclass(frozen=True)
class MocapStreamConfig:
    allowed_senders: tuple[str, ...] = param(
        ("127.0.0.1",), "IP addresses datagrams are accepted from (empty list = any)")
    object_names: tuple[str, ...] = param(
        (), "tracked objects to publish (empty list = every object in the stream)")
    latency_s: float = param(0.0, "mocap pipeline latency subtracted from the receive time",
                             min=0.0, max=1.0, unit="s")
    stale_timeout_s: float = param(0.05, "silence after which the stream is reported stale",
                                   min=0.001, max=10.0, unit="s")
    stamp_mode: str = param("frame_clock", "how poses are stamped: receive (arrival time), "
                            "frame_clock (frame number on a clock fitted to the arrivals, "
                            "free of network and scheduling jitter) or frame_number "
                            "(frame_epoch_s + frame / frame_rate_hz: a mocap clock synchronised "
                            "with ours, as the simulator's is)",
                            choices=("receive", "frame_clock", "frame_number"))
    frame_epoch_s: float = param(0.0, "time of frame 0 (frame_number mode)", unit="s")
    frame_rate_hz: float = param(100.0, "the Vicon system's frame rate (frame_clock mode)",
                                 min=1.0, max=2000.0, unit="Hz")
    world_from_vicon_rpy_rad: tuple[float, ...] = param(
        (0.0, 0.0, 0.0), "rotation Vicon world -> ROS world as roll, pitch, yaw (ZYX)",
        unit="rad")
    world_from_vicon_offset_m: tuple[float, ...] = param(
        (0.0, 0.0, 0.0), "position of the Vicon origin in the ROS world", unit="m")

    def __post_init__(self) -> None:
        if len(self.world_from_vicon_rpy_rad) != 3 or len(self.world_from_vicon_offset_m) != 3:
            raise ValueError(
                "world_from_vicon_rpy_rad and world_from_vicon_offset_m need 3 values each")


class FrameClock:
    """Capture times from frame numbers: t = frame * period + offset.

    The offset (the typical delay between a frame's nominal time and its arrival) is an
    exponential average of (receive time - frame * period) whose steps are clipped to
    `max_step_s`, so single late or early arrivals barely move it. The stamps keep the mocap
    system's own frame spacing instead of the jitter of the network, the receiving process
    and, under use_sim_time, the staleness of the local /clock (which can make a receive time
    earlier than the capture, so no one-sided bound such as a minimum would be safe). A
    jump of more than `max_jump_s` (bag loop, sim reset, Tracker restart) starts over.
    """

    def __init__(self, period_s: float, gain: float = 0.02, max_step_s: float = 0.005,
                 max_jump_s: float = 0.5) -> None:
        self.period_s = period_s
        self.gain = gain
        self.max_step_s = max_step_s
        self.max_jump_s = max_jump_s
        self._offset: float | None = None

    def reset(self) -> None:
        self._offset = None

    def stamp(self, frame_number: int, receive_time_s: float) -> float:
        nominal = frame_number * self.period_s
        measured = receive_time_s - nominal
        if self._offset is None or abs(measured - self._offset) > self.max_jump_s:
            self._offset = measured
        else:
            error = max(-self.max_step_s, min(self.max_step_s, measured - self._offset))
            self._offset += self.gain * error
        return nominal + self._offset


@dataclass(frozen=True)
class TrackedPose:
    """One object's pose from one datagram, in the ROS world frame."""

    name: str
    frame_number: int
    measurement: PoseMeasurement


@dataclass
class ObjectStats:
    rate: RateMeter = field(default_factory=RateMeter)
    occlusions: int = 0
    poses: int = 0
    last_receive_s: float | None = None


class MocapStream:
    """Stateful reader of one Vicon object stream."""

    def __init__(self, config: MocapStreamConfig | None = None) -> None:
        self.config = config or MocapStreamConfig()
        self._world_from_vicon = Rotation.from_euler("ZYX",
                                                     self.config.world_from_vicon_rpy_rad[::-1])
        self._offset = np.asarray(self.config.world_from_vicon_offset_m, float)
        self._identity = not any(self.config.world_from_vicon_rpy_rad) and not any(
            self.config.world_from_vicon_offset_m)
        self._last_frame: int | None = None
        self._last_receive_s: float | None = None
        self.counters: collections.Counter = collections.Counter()
        self.objects: dict[str, ObjectStats] = {}
        self.interarrival_s = Window(1000)
        self.frame_clock = FrameClock(1.0 / self.config.frame_rate_hz)

    def ingest(self, datagram: bytes, sender: str, receive_time_s: float) -> list[TrackedPose]:
        """Poses of the visible, wanted objects in one datagram (empty when it is dropped)."""
        allowed = self.config.allowed_senders
        if allowed and sender not in allowed:
            self.counters["rejected_sender"] += 1
            return []
        try:
            packet = vicon.decode(datagram)
        except vicon.ViconPacketError:
            self.counters["malformed"] += 1
            return []
        if not self._accept_frame(packet.frame_number):
            return []
        if self._last_receive_s is not None:
            self.interarrival_s.add(receive_time_s - self._last_receive_s)
        self._last_receive_s = receive_time_s
        self.counters["frames"] += 1
        stamp_s = self._stamp(packet.frame_number, receive_time_s) - self.config.latency_s
        poses = []
        for obj in packet.objects:
            if self.config.object_names and obj.name not in self.config.object_names:
                continue
            stats = self.objects.setdefault(obj.name, ObjectStats())
            if obj.occluded:
                stats.occlusions += 1
                self.counters["occluded"] += 1
                continue
            stats.poses += 1
            stats.rate.tick(receive_time_s)
            stats.last_receive_s = receive_time_s
            position, orientation = obj.position_m, obj.quaternion_xyzw()
            if not self._identity:
                position = self._world_from_vicon.apply(position) + self._offset
                orientation = (self._world_from_vicon * Rotation.from_quat(orientation)).as_quat()
            poses.append(TrackedPose(obj.name, packet.frame_number, PoseMeasurement(
                stamp_s, position, orientation)))
        return poses

    def _stamp(self, frame_number: int, receive_time_s: float) -> float:
        if self.config.stamp_mode == "receive":
            return receive_time_s
        if self.config.stamp_mode == "frame_number":
            return self.config.frame_epoch_s + frame_number / self.config.frame_rate_hz
        return self.frame_clock.stamp(frame_number, receive_time_s)

    def _accept_frame(self, frame_number: int) -> bool:
        last = self._last_frame
        if last is not None:
            if frame_number == last:
                self.counters["duplicate"] += 1
                return False
            if frame_number < last:
                if last - frame_number < RESTART_GAP_FRAMES:
                    self.counters["out_of_order"] += 1
                    return False
                self.counters["restart"] += 1
                self.frame_clock.reset()
            elif frame_number > last + 1:
                self.counters["missed_frames"] += frame_number - last - 1
        self._last_frame = frame_number
        return True

    def stale(self, now_s: float) -> bool:
        """No accepted datagram for longer than stale_timeout_s (or none yet)."""
        return (self._last_receive_s is None
                or now_s - self._last_receive_s > self.config.stale_timeout_s)

    def object_stale(self, name: str, now_s: float) -> bool:
        stats = self.objects.get(name)
        return (stats is None or stats.last_receive_s is None
                or now_s - stats.last_receive_s > self.config.stale_timeout_s)


def ros_name(object_name: str) -> str:
    """A Vicon object name as a valid ROS topic token (letters, digits, underscores)."""
    token = re.sub(r"[^A-Za-z0-9_]", "_", object_name)
    if not token or token[0].isdigit():
        token = f"_{token}"
    return token
