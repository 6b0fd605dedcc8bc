"""What a recorded fault flight shows: the report's FlightLog and figures, plus the
controller's and mission's phase changes, radio_bridge's reports of the vehicle's arming
and every node's /diagnostics over time.

Everything comes from the flight's bag (times are sim time: header stamps, and the
recorder's log time for messages without a header), so a test judges the flight from the
record, never from how long things took.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from uav_corridor.bag.reader import read_messages
from uav_corridor.common.corridor import CorridorGeometry
from uav_corridor.mission.flightlog import FlightLog, Series
from uav_corridor.mission.metrics import FlightMetrics, compute_metrics
from uav_corridor.ros import topics
from uav_corridor.ros.conversions.stamps import stamp_to_s
from uav_corridor.ros.flightlog import read_flight

#: camera position in base_link of the sim's default mount (the report uses the same)
CAMERA_OFFSET_M = (0.05, 0.0, 0.0)


@dataclass(frozen=True)
class DiagnosticSample:
    t_s: float
    level: int
    message: str
    values: dict[str, str]

    def number(self, key: str) -> float:
        """A figure as a number (NaN when absent or not numeric; True/False -> 1/0)."""
        text = self.values.get(key)
        if text is None:
            return math.nan
        if text in ("True", "False"):
            return float(text == "True")
        try:
            return float(text)
        except ValueError:
            return math.nan


@dataclass(frozen=True)
class FlightEvidence:
    log: FlightLog
    metrics: FlightMetrics
    truth_orientation: Series
    controller_phases: tuple[tuple[float, str], ...]
    mission_phases: tuple[tuple[float, str], ...]  # full text, e.g. "failed: <reason>"
    diagnostics: dict[str, tuple[DiagnosticSample, ...]]
    image_stamps: np.ndarray  # /camera/image_raw header stamps
    segment_stamps: np.ndarray  # /vision/segments: one per frame the vision processed
    arming_reports: tuple[tuple[float, str], ...] = ()  # /vehicle/arming (radio_bridge)

    @property
    def final_mission_phase(self) -> str:
        return self.mission_phases[-1][1] if self.mission_phases else ""

    @property
    def end_s(self) -> float:
        return float(self.log.truth_position.t_s[-1]) if len(self.log.truth_position) else 0.0

    def samples(self, node: str) -> tuple[DiagnosticSample, ...]:
        return self.diagnostics.get(node, ())

    def figure(self, node: str, key: str, at_s: float = math.inf) -> float:
        """A node's figure in its last /diagnostics at or before `at_s` (NaN if none)."""
        value = math.nan
        for sample in self.samples(node):
            if sample.t_s > at_s:
                break
            number = sample.number(key)
            if math.isfinite(number):
                value = number
        return value

    def figure_change(self, node: str, key: str, t0_s: float, t1_s: float) -> float:
        """How much a counter grew from its last report before t0 to its first after t1
        (a counter absent before t0 counts from 0)."""
        before = self.figure(node, key, t0_s)
        after = math.nan
        for sample in self.samples(node):
            if sample.t_s >= t1_s and math.isfinite(sample.number(key)):
                after = sample.number(key)
                break
        if not math.isfinite(after):
            after = self.figure(node, key)
        return after - (before if math.isfinite(before) else 0.0)

    def controller_phases_between(self, t0_s: float, t1_s: float) -> list[str]:
        """The controller phases in force at any time in [t0, t1]."""
        out: list[str] = []
        for t, phase in self.controller_phases:
            if t <= t0_s:
                out = [phase]
            elif t <= t1_s:
                out.append(phase)
        return out

    def phase_spans(self, phase: str) -> list[tuple[float, float]]:
        """Controller phase spans [(start, end)] of one phase name."""
        spans = []
        changes = [*self.controller_phases, (self.end_s, "")]
        for (t, name), (t_next, _) in itertools.pairwise(changes):
            if name == phase:
                spans.append((t, t_next))
        return spans

    def vision_stamps(self) -> np.ndarray:
        return self.log.vision_offsets.t_s

    def truth_between(self, t0_s: float, t1_s: float) -> Series:
        return self.log.truth_position.between(t0_s, t1_s)


def _header_s(msg: object, time_ns: int) -> float:
    header = getattr(msg, "header", None)
    if header is not None:
        t = stamp_to_s(header.stamp)
        if t > 0:
            return t
    return time_ns * 1e-9


def read_evidence(bag: Path, corridor: CorridorGeometry) -> FlightEvidence:
    """Read a fault flight's bag (a directory of MCAP files or one file)."""
    flight = read_flight(bag, corridor, camera_offset_m=CAMERA_OFFSET_M, image_every_s=1e9)
    metrics = compute_metrics(flight.log, truth_orientation=flight.truth_orientation)
    controller: list[tuple[float, str]] = []
    mission: list[tuple[float, str]] = []
    diagnostics: dict[str, list[DiagnosticSample]] = {}
    stamps: dict[str, list[float]] = {f"/{topics.CAMERA_IMAGE}": [],
                                      f"/{topics.SEGMENTS}": []}
    arming: list[tuple[float, str]] = []
    wanted = (f"/{topics.CONTROLLER_PHASE}", f"/{topics.MISSION_PHASE}", topics.DIAGNOSTICS,
              f"/{topics.VEHICLE_ARMING}", *stamps)
    for topic, msg, time_ns in read_messages(bag, wanted):
        if topic in stamps:
            stamps[topic].append(_header_s(msg, time_ns))
        elif topic == topics.DIAGNOSTICS:
            t = _header_s(msg, time_ns)
            for status in msg.status:
                diagnostics.setdefault(status.name, []).append(DiagnosticSample(
                    t, int.from_bytes(status.level, "little") if isinstance(
                        status.level, bytes) else int(status.level), status.message,
                    {kv.key: kv.value for kv in status.values}))
        elif topic.lstrip("/") == topics.CONTROLLER_PHASE:
            controller.append((time_ns * 1e-9, msg.data))
        elif topic.lstrip("/") == topics.VEHICLE_ARMING:
            arming.append((time_ns * 1e-9, msg.data))
        else:
            mission.append((time_ns * 1e-9, msg.data))
    return FlightEvidence(
        flight.log, metrics, flight.truth_orientation, tuple(controller), tuple(mission),
        {name: tuple(sorted(s, key=lambda x: x.t_s)) for name, s in diagnostics.items()},
        np.sort(stamps[f"/{topics.CAMERA_IMAGE}"]), np.sort(stamps[f"/{topics.SEGMENTS}"]),
        tuple(arming))


def find_bag(out_dir: Path) -> Path | None:
    """The flight's bag under a run directory (the demo layout: <out>/flight/*.mcap)."""
    candidates: Iterable[Path] = sorted(out_dir.glob("flight*/*.mcap"))
    for mcap in candidates:
        return mcap.parent
    files = sorted(out_dir.glob("flight*.mcap"))
    return files[0] if files else None
