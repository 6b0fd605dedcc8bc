"""Commanded to fly, not flying (finding R5): the vehicle's vertical acceleration, as the
odometry shows it, against what the commanded thrust should give it.

A DSM2 vehicle says nothing back: when its receiver failsafe took over (link cut) or it
disarmed (on touchdown, a damaged frame on the floor), the ground station goes on flying
the mission with the vehicle descending on its own, or resting on the floor. What gives it
away is that the vehicle does not respond to the thrust: no climb under climb thrust, a
descent under hover thrust.

Expected vertical acceleration of a command (world z, up), with the learnt hover thrust
`T_h` (it holds the weight, mass and thrust-model error included):

    a_cmd = g (T cos(roll) cos(pitch) / T_h - 1),   clipped at 0 from below while the
                                                    vehicle rests on the floor

Measured: the second difference of the odometry height over the window `W` (t0, t1 =
t0 + W/2, t2 = t0 + W, t2 the newest odometry stamp): `z0 - 2 z1 + z2`, which is the
acceleration weighted with a triangle kernel K (0 at t0 and t2, W/2 at t1, integral
(W/2)^2). The same kernel over the commands (as issued, in the same clock) gives the
expected value; no velocity estimate is needed (a restarted estimate starts at rest, which
would look like a sudden acceleration). The deficit

    d = (integral K a_cmd - (z0 - 2 z1 + z2)) / (W/2)^2

is about 0 in flight (model error of the learnt hover thrust, rotor lag), about g for a
vehicle whose motors are off, and the commanded surplus for one resting on the floor under
climb thrust. Not flying: `d > accel_deficit_m_s2` for `confirm_s`.
"""

from __future__ import annotations

import collections
import math
from dataclasses import dataclass

from uav_corridor.common.constants import GRAVITY_M_S2
from uav_corridor.control.config import NotFlyingConfig

#: at most one judgement per this much odometry time (the kernel sum runs over the window)
JUDGE_PERIOD_S = 0.04
#: commands closer together than this are averaged into one piece of the expected series
COMMAND_PIECE_S = 0.01


@dataclass(frozen=True)
class NotFlyingVerdict:
    not_flying: bool
    deficit_m_s2: float  # NaN until a whole window of odometry and commands is in
    resting: bool  # the vehicle rests on the floor (else it is in the air, descending)


def expected_accel_m_s2(thrust: float, roll_rad: float, pitch_rad: float,
                        hover_thrust: float) -> float:
    """Vertical acceleration (up) a command gives a vehicle hovering at `hover_thrust`."""
    lift = thrust * math.cos(roll_rad) * math.cos(pitch_rad) / max(hover_thrust, 1e-3)
    return GRAVITY_M_S2 * (lift - 1.0)


def _kernel_integral(a: float, b: float, t0: float, t1: float, t2: float) -> float:
    """Integral of the triangle kernel (0 at t0 and t2, peak at t1) over [a, b]."""
    a, b = max(a, t0), min(b, t2)
    if b <= a:
        return 0.0
    total = 0.0
    lo, hi = a, min(b, t1)
    if hi > lo:
        total += ((hi - t0) ** 2 - (lo - t0) ** 2) / 2.0
    lo, hi = max(a, t1), b
    if hi > lo:
        total += ((t2 - lo) ** 2 - (t2 - hi) ** 2) / 2.0
    return total


class NotFlyingMonitor:
    """Feed it every command (`command`) and every odometry height (`odometry`) while the
    vehicle should be flying; `reset` when it should not (on the ground, failsafe)."""

    def __init__(self, config: NotFlyingConfig, ground_z_m: float,
                 resting_height_m: float) -> None:
        self.config = config
        self.ground_z_m = ground_z_m
        self.resting_height_m = resting_height_m
        # (start, mean accel, commands averaged) pieces of the expected acceleration
        self._commands: collections.deque[tuple[float, float, int]] = collections.deque()
        self._heights: collections.deque[tuple[float, float]] = collections.deque()
        self._since_s: float | None = None
        self._judged_s = -math.inf
        self.last = NotFlyingVerdict(False, math.nan, False)

    def reset(self) -> None:
        self._commands.clear()
        self._heights.clear()
        self._since_s = None
        self._judged_s = -math.inf
        self.last = NotFlyingVerdict(False, math.nan, False)

    def resting(self, z_m: float) -> bool:
        return z_m - self.ground_z_m < self.resting_height_m

    def command(self, t_s: float, accel_m_s2: float, z_m: float) -> None:
        """The expected vertical acceleration of the command issued at `t_s` (until the
        next one), with the height the vehicle was at."""
        if self.resting(z_m):
            accel_m_s2 = max(accel_m_s2, 0.0)  # the floor holds it up
        if self._commands and t_s - self._commands[-1][0] < COMMAND_PIECE_S:
            start, mean, n = self._commands[-1]
            self._commands[-1] = (start, mean + (accel_m_s2 - mean) / (n + 1), n + 1)
        else:
            self._commands.append((t_s, accel_m_s2, 1))

    def odometry(self, stamp_s: float, z_m: float) -> None:
        if not self._heights or stamp_s > self._heights[-1][0]:
            self._heights.append((stamp_s, z_m))

    def judge(self) -> NotFlyingVerdict:
        """The verdict on the newest window (the previous one between judgements)."""
        if not self.config.enabled or not self._heights or not self._commands:
            return self.last
        t2, z2 = self._heights[-1]
        if t2 - self._judged_s < JUDGE_PERIOD_S:
            return self.last
        self._judged_s = t2
        w = self.config.window_s
        t0, t1 = t2 - w, t2 - w / 2.0
        self._trim(t0)
        if self._heights[0][0] > t0 or self._commands[0][0] > t0:
            return self.last  # not a whole window yet
        measured = self._height_at(t0) - 2.0 * self._height_at(t1) + z2
        expected = 0.0
        commands = self._commands
        for i, (t_a, accel, _n) in enumerate(commands):
            t_b = commands[i + 1][0] if i + 1 < len(commands) else t2
            expected += accel * _kernel_integral(t_a, t_b, t0, t1, t2)
        deficit = (expected - measured) / (w / 2.0) ** 2
        if deficit > self.config.accel_deficit_m_s2:
            self._since_s = t2 if self._since_s is None else self._since_s
        else:
            self._since_s = None
        confirmed = self._since_s is not None and t2 - self._since_s >= self.config.confirm_s
        self.last = NotFlyingVerdict(confirmed, deficit, self.resting(z2))
        return self.last

    def _trim(self, t0_s: float) -> None:
        """Keep one sample at or before t0 (each series is piecewise from its samples)."""
        for series in (self._heights, self._commands):
            while len(series) > 1 and series[1][0] <= t0_s:
                series.popleft()

    def _height_at(self, t_s: float) -> float:
        previous = self._heights[0]
        for sample in self._heights:
            if sample[0] >= t_s:
                if sample[0] == previous[0]:
                    return sample[1]
                f = (t_s - previous[0]) / (sample[0] - previous[0])
                return previous[1] + f * (sample[1] - previous[1])
            previous = sample
        return previous[1]
