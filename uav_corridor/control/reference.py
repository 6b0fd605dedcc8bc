"""References for the position controller: where the vehicle should be at time t.

A reference is a chain of straight segments in the world frame (ENU), each flown with a
trapezoidal speed profile (accelerate at a_max, cruise at v_max, brake), so that the setpoint
carries a consistent velocity and acceleration for the control law's feed-forward. Hover is a
zero-length segment; waypoints are one segment per leg; "follow the corridor" is one segment
along its centre line.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass

from uav_corridor.common.corridor import CorridorGeometry

Vec3 = tuple[float, float, float]
ZERO: Vec3 = (0.0, 0.0, 0.0)


class ReferenceKind(enum.Enum):
    """What a reference was made for (reported with each tick)."""

    HOLD = "hold"
    TAKEOFF = "takeoff"
    LAND = "land"
    GOAL = "goal"
    WAYPOINTS = "waypoints"
    CORRIDOR = "corridor"
    PATH = "path"


class ReferenceError(ValueError):
    """A reference that cannot be flown (non-finite points, empty path, bad limits)."""


@dataclass(frozen=True)
class Setpoint:
    """The reference state at one instant (world frame)."""

    position_m: Vec3
    velocity_m_s: Vec3
    accel_m_s2: Vec3
    yaw_rad: float


def _finite(p: Sequence[float], what: str) -> Vec3:
    if len(p) != 3 or not all(math.isfinite(v) for v in p):
        raise ReferenceError(f"{what} must be 3 finite numbers, got {tuple(p)}")
    return float(p[0]), float(p[1]), float(p[2])


class Segment:
    """A straight leg from `start` to `end` starting at `t0_s`, trapezoidal speed profile."""

    def __init__(self, start: Sequence[float], end: Sequence[float], t0_s: float,
                 max_speed_m_s: float, max_accel_m_s2: float) -> None:
        if not (max_speed_m_s > 0 and max_accel_m_s2 > 0):
            raise ReferenceError("segment speed and acceleration limits must be positive")
        self.start = _finite(start, "segment start")
        self.end = _finite(end, "segment end")
        self.t0_s = t0_s
        d = [e - s for s, e in zip(self.start, self.end, strict=True)]
        self.length_m = math.sqrt(sum(v * v for v in d))
        self.direction: Vec3 = ((d[0] / self.length_m, d[1] / self.length_m,
                                 d[2] / self.length_m) if self.length_m > 1e-9 else ZERO)
        a = max_accel_m_s2
        v = min(max_speed_m_s, math.sqrt(self.length_m * a))  # triangular when short
        self._a, self._v = a, v
        self._t_acc = v / a if v > 0 else 0.0
        cruise = self.length_m - v * self._t_acc
        self._t_cruise = cruise / v if v > 0 else 0.0
        self.duration_s = 2 * self._t_acc + self._t_cruise

    def done(self, t_s: float) -> bool:
        return t_s - self.t0_s >= self.duration_s - 1e-9

    def sample(self, t_s: float) -> tuple[Vec3, Vec3, Vec3]:
        """(position, velocity, acceleration) at `t_s` (held at the ends)."""
        t = min(max(t_s - self.t0_s, 0.0), self.duration_s)
        a, v, ta, tc = self._a, self._v, self._t_acc, self._t_cruise
        if t < ta:
            s, sv, sa = 0.5 * a * t * t, a * t, a
        elif t < ta + tc:
            s, sv, sa = 0.5 * a * ta * ta + v * (t - ta), v, 0.0
        elif t < self.duration_s:
            tr = self.duration_s - t
            s, sv, sa = self.length_m - 0.5 * a * tr * tr, a * tr, -a
        else:
            s, sv, sa = self.length_m, 0.0, 0.0
        u = self.direction
        pos = (self.start[0] + s * u[0], self.start[1] + s * u[1], self.start[2] + s * u[2])
        return pos, (sv * u[0], sv * u[1], sv * u[2]), (sa * u[0], sa * u[1], sa * u[2])


class Reference:
    """Segments flown one after the other with a fixed heading."""

    def __init__(self, segments: Sequence[Segment], yaw_rad: float,
                 kind: ReferenceKind) -> None:
        if not segments:
            raise ReferenceError("a reference needs at least one segment")
        if not math.isfinite(yaw_rad):
            raise ReferenceError("reference yaw must be finite")
        self.segments = list(segments)
        self.yaw_rad = yaw_rad
        self.kind = kind
        self.index = 0

    def sample(self, t_s: float) -> Setpoint:
        while self.index < len(self.segments) - 1 and self.segments[self.index].done(t_s):
            self.index += 1
        pos, vel, acc = self.segments[self.index].sample(t_s)
        return Setpoint(pos, vel, acc, self.yaw_rad)

    def finished(self, t_s: float) -> bool:
        return self.index == len(self.segments) - 1 and self.segments[-1].done(t_s)

    @property
    def goal_m(self) -> Vec3:
        return self.segments[-1].end

    @property
    def waypoint_index(self) -> int:
        return self.index


def hold(point: Sequence[float], yaw_rad: float, t_s: float) -> Reference:
    p = _finite(point, "hold point")
    return Reference([Segment(p, p, t_s, 1.0, 1.0)], yaw_rad, ReferenceKind.HOLD)


def path(start: Sequence[float], waypoints: Sequence[Sequence[float]], yaw_rad: float,
         t_s: float, max_speed_m_s: float, max_accel_m_s2: float,
         kind: ReferenceKind = ReferenceKind.PATH) -> Reference:
    """Legs start -> w0 -> w1 -> ..., each starting when the previous one ends."""
    if not waypoints:
        raise ReferenceError("a path needs at least one waypoint")
    segments = []
    here, t0 = _finite(start, "path start"), t_s
    for i, w in enumerate(waypoints):
        seg = Segment(here, _finite(w, f"waypoint {i}"), t0, max_speed_m_s, max_accel_m_s2)
        segments.append(seg)
        here, t0 = seg.end, t0 + seg.duration_s
    return Reference(segments, yaw_rad, kind)


def corridor_centre_line(geometry: CorridorGeometry, position_m: Sequence[float], t_s: float,
                         speed_m_s: float, max_accel_m_s2: float, end_margin_m: float
                         ) -> Reference:
    """From the centre-line point abreast of `position_m` to `end_margin_m` before the
    corridor's far end, heading along the corridor."""
    p = geometry.to_corridor(_finite(position_m, "position"))
    x_end = max(geometry.length_m - end_margin_m, 0.0)
    x_start = min(max(float(p[0]), 0.0), x_end)
    start = tuple(float(v) for v in geometry.to_world((x_start, 0.0, 0.0)))
    end = tuple(float(v) for v in geometry.to_world((x_end, 0.0, 0.0)))
    return Reference([Segment(start, end, t_s, speed_m_s, max_accel_m_s2)],
                     geometry.yaw_rad, ReferenceKind.CORRIDOR)
