"""A flight as time series (what the report is computed from), built from a bag or live.

All positions/velocities are in the world frame (REP-103 ENU); times in seconds of the
flight's clock (sim time in the closed loop).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from uav_corridor.common.corridor import CorridorGeometry


@dataclass(frozen=True)
class Series:
    """Samples at times `t_s` (N,) with values (N, k); `between` is half-open [t0, t1)."""

    t_s: np.ndarray
    values: np.ndarray

    def __post_init__(self) -> None:
        t = np.asarray(self.t_s, float).reshape(-1)
        v = np.asarray(self.values, float)
        if v.ndim == 1:
            v = v.reshape(-1, 1)
        if len(v) != len(t):
            raise ValueError(f"{len(t)} times but {len(v)} values")
        order = np.argsort(t, kind="stable")
        object.__setattr__(self, "t_s", t[order])
        object.__setattr__(self, "values", v[order])

    def __len__(self) -> int:
        return len(self.t_s)

    @classmethod
    def empty(cls, width: int) -> Series:
        return cls(np.zeros(0), np.zeros((0, width)))

    def at(self, t_s: np.ndarray) -> np.ndarray:
        """Values linearly interpolated at times `t_s` (NaN outside the series)."""
        t_s = np.asarray(t_s, float)
        if len(self) < 2:
            return np.full((len(t_s), self.values.shape[1]), np.nan)
        out = np.column_stack([np.interp(t_s, self.t_s, self.values[:, k], left=np.nan,
                                         right=np.nan) for k in range(self.values.shape[1])])
        return out

    def between(self, t0_s: float, t1_s: float) -> Series:
        mask = (self.t_s >= t0_s) & (self.t_s < t1_s)
        return Series(self.t_s[mask], self.values[mask])


@dataclass(frozen=True)
class PhaseSpan:
    name: str
    start_s: float
    end_s: float


@dataclass(frozen=True)
class FlightLog:
    """Everything the report needs about one flight."""

    corridor: CorridorGeometry
    truth_position: Series  # (N, 3) m
    truth_velocity: Series  # (N, 3) m/s
    estimate_position: Series = field(default_factory=lambda: Series.empty(3))
    estimate_velocity: Series = field(default_factory=lambda: Series.empty(3))
    setpoint_position: Series = field(default_factory=lambda: Series.empty(3))
    vision_offsets: Series = field(default_factory=lambda: Series.empty(2))  # y_r, z_r
    commands: Series = field(default_factory=lambda: Series.empty(5))  # roll, pitch, yaw rate,
    #                                                      thrust, armed
    phases: tuple[PhaseSpan, ...] = ()
    contacts: tuple[tuple[float, tuple[float, float, float]], ...] = ()
    node_figures: dict[str, dict[str, str]] = field(default_factory=dict)  # /diagnostics, last
    camera_offset_m: tuple[float, float, float] = (0.0, 0.0, 0.0)  # camera in base_link
    mocap_position: Series = field(default_factory=lambda: Series.empty(3))  # poses received
    estimate_yaw: Series = field(default_factory=lambda: Series.empty(1))  # rad

    @property
    def start_s(self) -> float:
        return float(self.truth_position.t_s[0]) if len(self.truth_position) else 0.0

    @property
    def end_s(self) -> float:
        return float(self.truth_position.t_s[-1]) if len(self.truth_position) else 0.0

    def spans(self, name: str) -> list[PhaseSpan]:
        return [p for p in self.phases if p.name == name]


def phase_spans(changes: list[tuple[float, str]], end_s: float) -> tuple[PhaseSpan, ...]:
    """Phase change events (time, new phase) -> spans, the last one ending at `end_s`."""
    changes = sorted(changes)
    spans = []
    for i, (t, name) in enumerate(changes):
        t_end = changes[i + 1][0] if i + 1 < len(changes) else end_s
        if t_end > t:
            spans.append(PhaseSpan(name, t, t_end))
    return tuple(spans)
