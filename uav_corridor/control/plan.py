"""The corridor plan: where in the corridor's cross-section the vehicle flies, along it.

Corridor frame (common.corridor): x along the corridor from the entrance, y left, z up. The
plan (`CorridorPlanConfig`) is a lateral and a vertical offset as smooth functions of x,
in fractions of the half-width and the half-height (issue 15's vision-only flight):

    y(x) = start_y                       up to halfway (`step_at` of the flown length),
           step_y                        after it;
    z(x) = 0, then climb_z               from `climb_from` of the flown length;

each change is flown as a cosine blend over `transition_m` of x (centred on where it
happens), and the lateral offset is reached from the centre line before the entrance over
the approach. `PlanReference` flies x with one trapezoidal speed profile (no stop at the
changes) and samples y(x), z(x) with their derivatives, so the setpoint's velocity and
acceleration stay consistent for the control law's feed-forward:

    p = (x, y(x), z(x)),   v = x' (1, y', z'),   a = x'' (1, y', z') + x'^2 (0, y'', z'').

Flown back (`back`), the same offsets are flown in reverse, with the same heading (the
vehicle reverses: the camera keeps looking down the corridor), to the point the plan
started from.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from uav_corridor.common.corridor import CorridorGeometry
from uav_corridor.control.reference import Reference, ReferenceKind, Segment, Setpoint
from uav_corridor.util.config import param

Vec3 = tuple[float, float, float]
SHAPES = ("centre_line", "offsets")


@dataclass(frozen=True)
class CorridorPlanConfig:
    shape: str = param("centre_line", "centre_line: along the centre line to "
                       "mission.corridor_end_margin_m before the end; offsets: the plan "
                       "below, there and (a second follow_corridor) back", choices=SHAPES)
    end_margin_m: float = param(4.0, "offsets: the far end of the plan, this far before the "
                                "end wall (where the camera still sees the corridor's edges)",
                                min=0.0, max=100.0, unit="m")
    start_y: float = param(0.3, "lateral offset from the entrance, fraction of the "
                           "half-width (+ left)", min=-0.9, max=0.9)
    step_y: float = param(-0.3, "lateral offset after the step", min=-0.9, max=0.9)
    step_at: float = param(0.5, "where the step is, fraction of the flown length", min=0.0,
                           max=1.0)
    climb_z: float = param(0.3, "vertical offset after the climb, fraction of the "
                           "half-height (+ up)", min=-0.9, max=0.9)
    climb_from: float = param(2.0 / 3.0, "where the climb is, fraction of the flown length",
                              min=0.0, max=1.0)
    transition_m: float = param(1.0, "length along the corridor over which a step or the "
                                "climb is flown", min=0.05, max=20.0, unit="m")
    vision_offsets: bool = param(True, "in the corridor phase, replace the odometry's "
                                 "lateral and vertical position by the vision's offsets (the "
                                 "mocap flight); false when the observer fuses the vision")


def _blend(u: float) -> tuple[float, float, float]:
    """Cosine blend 0 -> 1 over u in [0, 1]: value, d/du, d2/du2."""
    if u <= 0.0 or u >= 1.0:
        return (0.0 if u <= 0.0 else 1.0), 0.0, 0.0
    return (0.5 - 0.5 * math.cos(math.pi * u), 0.5 * math.pi * math.sin(math.pi * u),
            0.5 * math.pi * math.pi * math.cos(math.pi * u))


@dataclass(frozen=True)
class Profile:
    """An offset as a function of x: `base` plus steps (centre x, length, change)."""

    base: float
    steps: tuple[tuple[float, float, float], ...]

    def at(self, x: float) -> tuple[float, float, float]:
        """(value, d/dx, d2/dx2)."""
        value, d1, d2 = self.base, 0.0, 0.0
        for centre, length, change in self.steps:
            s, ds, dds = _blend((x - centre) / length + 0.5)
            value += change * s
            d1 += change * ds / length
            d2 += change * dds / (length * length)
        return value, d1, d2


@dataclass(frozen=True)
class CorridorPlan:
    """The plan in the corridor frame: lateral and vertical offsets (metres) along x."""

    x_end_m: float
    lateral: Profile
    vertical: Profile

    def offsets_m(self, x: float) -> tuple[float, float]:
        return self.lateral.at(x)[0], self.vertical.at(x)[0]


def corridor_plan(geometry: CorridorGeometry, config: CorridorPlanConfig,
                  start_m: Sequence[float]) -> CorridorPlan:
    """The plan for a flight starting at `start_m` (corridor frame; before the entrance when
    it starts in the room): from the start's offsets onto the plan's over `transition_m`
    ending at the entrance (or starting where it starts, inside the corridor)."""
    x_end = max(geometry.length_m - config.end_margin_m, 0.5)
    hw, hh, t = geometry.half_width_m, geometry.half_height_m, config.transition_m
    x0, y0, z0 = (float(v) for v in start_m)
    onto = -t / 2 if x0 <= -t else x0 + t / 2  # centre of the blend onto the plan
    lateral = ((onto, t, config.start_y * hw - y0),
               (config.step_at * x_end, t, (config.step_y - config.start_y) * hw))
    vertical = ((onto, t, -z0), (config.climb_from * x_end, t, config.climb_z * hh))
    return CorridorPlan(x_end, Profile(y0, lateral), Profile(z0, vertical))


class PlanReference(Reference):
    """Flies x from `x_from` to `x_to` (corridor frame) with one trapezoidal profile and the
    plan's offsets at each x; heading along the corridor."""

    def __init__(self, geometry: CorridorGeometry, plan: CorridorPlan, x_from_m: float,
                 x_to_m: float, t_s: float, speed_m_s: float, max_accel_m_s2: float) -> None:
        self.geometry, self.plan = geometry, plan
        self._along = Segment((x_from_m, 0.0, 0.0), (x_to_m, 0.0, 0.0), t_s, speed_m_s,
                              max_accel_m_s2)
        super().__init__([self._along], geometry.yaw_rad, ReferenceKind.CORRIDOR)
        self._goal = self._point(x_to_m)

    def _point(self, x: float) -> Vec3:
        y, z = self.plan.offsets_m(x)
        return tuple(float(v) for v in self.geometry.to_world((x, y, z)))  # type: ignore[return-value]

    def sample(self, t_s: float) -> Setpoint:
        (x, _, _), (vx, _, _), (ax, _, _) = self._along.sample(t_s)
        y, y1, y2 = self.plan.lateral.at(x)
        z, z1, z2 = self.plan.vertical.at(x)
        r = self.geometry.world_from_corridor()
        pos = self.geometry.to_world((x, y, z))
        vel = r @ (vx, vx * y1, vx * z1)
        acc = r @ (ax, ax * y1 + vx * vx * y2, ax * z1 + vx * vx * z2)
        return Setpoint(tuple(float(v) for v in pos), tuple(float(v) for v in vel),  # type: ignore[arg-type]
                        tuple(float(v) for v in acc), self.yaw_rad)  # type: ignore[arg-type]

    @property
    def goal_m(self) -> Vec3:
        return self._goal


#: this close (along the corridor) to an end of the plan counts as being there
AT_END_M = 0.25


def plan_legs(geometry: CorridorGeometry, plan: CorridorPlan, here_m: Sequence[float],
              home_x_m: float, back: bool) -> tuple[float, float, bool]:
    """(x from, x to, back) of the next leg from where the vehicle is (corridor frame): on
    in the direction it was flying (`back`: towards `home_x_m`), back from the plan's far
    end, in from home."""
    x = float(geometry.to_corridor(here_m)[0])
    if x >= plan.x_end_m - AT_END_M:
        back = True
    elif x <= home_x_m + AT_END_M:
        back = False
    return (x, home_x_m, True) if back else (x, plan.x_end_m, False)
