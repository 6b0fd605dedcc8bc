"""Build the report's FlightLog from a recorded flight (an MCAP bag of the closed loop).

Times are header stamps (sim time); the bag is read in-process without DDS, MCAP or sqlite3
(`uav_corridor.bag.reader`). The recorder's gap and drop figures (R9) come from the bag's
metadata, which holds the final ones, and replace its last recorded /diagnostics figures.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from uav_corridor.bag.gaps import RecordingHealth
from uav_corridor.bag.reader import BagReader, read_messages
from uav_corridor.common.corridor import CorridorGeometry
from uav_corridor.mission.flightlog import FlightLog, Series, phase_spans
from uav_corridor.ros import topics
from uav_corridor.ros.conversions.command import joy_to_command
from uav_corridor.ros.conversions.image import image_to_array
from uav_corridor.ros.conversions.odometry import odometry_to_estimate
from uav_corridor.ros.conversions.stamps import stamp_to_s

#: topics the report reads (resolved in the root namespace)
REPORT_TOPICS = (*(f"/{t}" for t in (
    topics.SIM_GROUND_TRUTH, topics.ODOMETRY, topics.CORRIDOR_OFFSET, topics.COMMAND,
    topics.MISSION_PHASE, topics.SIM_CONTACT, topics.CONTROLLER_SETPOINT,
    topics.CAMERA_IMAGE, topics.mocap_pose("uav"))), topics.DIAGNOSTICS)


@dataclass
class _Columns:
    t: list[float] = field(default_factory=list)
    rows: list[list[float]] = field(default_factory=list)

    def add(self, t: float, row: Iterable[float]) -> None:
        self.t.append(t)
        self.rows.append(list(row))

    def series(self, width: int) -> Series:
        if not self.t:
            return Series.empty(width)
        return Series(np.array(self.t), np.array(self.rows, float))


@dataclass(frozen=True)
class RecordedFlight:
    log: FlightLog
    truth_orientation: Series  # (N, 4) xyzw, for the camera's true position
    images: tuple[tuple[float, np.ndarray], ...]  # a sample of camera frames


def read_flight(bag: Path, corridor: CorridorGeometry,
                camera_offset_m: tuple[float, float, float] = (0.0, 0.0, 0.0),
                image_every_s: float = 1.0) -> RecordedFlight:
    truth_p, truth_v, truth_q = _Columns(), _Columns(), _Columns()
    est_p, est_v, setpoint, vision, commands, mocap, est_yaw = (_Columns() for _ in range(7))
    phases: list[tuple[float, str]] = []
    contacts: list[tuple[float, tuple[float, float, float]]] = []
    figures: dict[str, dict[str, str]] = {}
    images: list[tuple[float, np.ndarray]] = []
    next_image_s = -np.inf
    last_s = 0.0
    for topic, msg, time_ns in read_messages(bag, REPORT_TOPICS):
        name = topic.lstrip("/")
        if name in (topics.SIM_GROUND_TRUTH, topics.ODOMETRY):
            est = odometry_to_estimate(msg)
            p, v = (truth_p, truth_v) if name == topics.SIM_GROUND_TRUTH else (est_p, est_v)
            p.add(est.stamp_s, est.position_m)
            v.add(est.stamp_s, est.velocity_m_s)
            if name == topics.SIM_GROUND_TRUTH:
                truth_q.add(est.stamp_s, est.orientation_xyzw)
            else:
                x, y, z, w = est.orientation_xyzw
                est_yaw.add(est.stamp_s, (math.atan2(2 * (w * z + x * y),
                                                     1 - 2 * (y * y + z * z)),))
                last_s = max(last_s, est.stamp_s)
        elif name == topics.mocap_pose("uav"):
            pos = msg.pose.position
            mocap.add(stamp_to_s(msg.header.stamp), (pos.x, pos.y, pos.z))
        elif name == topics.CORRIDOR_OFFSET:
            vision.add(stamp_to_s(msg.header.stamp), (msg.vector.y, msg.vector.z))
        elif name == topics.COMMAND:
            cmd = joy_to_command(msg)
            commands.add(cmd.stamp_s, (cmd.roll_rad, cmd.pitch_rad, cmd.yaw_rate_rad_s,
                                       cmd.thrust, float(cmd.armed)))
        elif name == topics.CONTROLLER_SETPOINT:
            pos = msg.pose.position
            setpoint.add(stamp_to_s(msg.header.stamp), (pos.x, pos.y, pos.z))
        elif name == topics.MISSION_PHASE:
            phases.append((time_ns * 1e-9, msg.data.split(":")[0]))
        elif name == topics.SIM_CONTACT:
            p = msg.point
            contacts.append((stamp_to_s(msg.header.stamp), (p.x, p.y, p.z)))
        elif name == topics.CAMERA_IMAGE:
            t = stamp_to_s(msg.header.stamp)
            if t >= next_image_s:
                next_image_s = t + image_every_s
                images.append((t, np.array(image_to_array(msg))))
        elif topic == topics.DIAGNOSTICS:
            for status in msg.status:
                figures[status.name] = {kv.key: kv.value for kv in status.values}
    health = RecordingHealth.from_custom_data(BagReader(bag).summary().custom_data)
    if health is not None:
        figures["bag_recorder"] = {**figures.get("bag_recorder", {}), **health.figures()}
    log = FlightLog(
        corridor=corridor, truth_position=truth_p.series(3), truth_velocity=truth_v.series(3),
        estimate_position=est_p.series(3), estimate_velocity=est_v.series(3),
        setpoint_position=setpoint.series(3), vision_offsets=vision.series(2),
        commands=commands.series(5), phases=phase_spans(phases, last_s),
        mocap_position=mocap.series(3), estimate_yaw=est_yaw.series(1),
        contacts=tuple(contacts), node_figures=figures, camera_offset_m=camera_offset_m)
    return RecordedFlight(log, truth_q.series(4), tuple(images))
