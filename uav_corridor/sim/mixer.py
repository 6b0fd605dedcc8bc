"""Rotor layouts and the mixer (control allocation), both derived from the geometry.

Body frame base_link (FLU). A rotor at (x_i, y_i) with thrust f_i along +z gives the body
moment r_i x f_i z = (y_i f_i, -x_i f_i, 0); its drag torque is -s_i (k_m / k_f) f_i about z,
with s_i = +1 for a rotor spinning counter-clockwise seen from above (spin vector +z) and
-1 for clockwise (the reaction on the frame is opposite to the spin). Stacking these gives
the allocation matrix B (4 x n) with [F, Mx, My, Mz] = B f; the mixer is its pseudo-inverse,
so no airframe has a hand-typed mixing table.

Layouts (angles counter-clockwise from the nose, seen from above):
- quad_plus: the seed's "+" (ch. 1.3.1): 1 front and 2 rear clockwise, 3 right and 4 left
  counter-clockwise.
- quad_x: 1 front-right and 2 rear-left counter-clockwise, 3 front-left and 4 rear-right
  clockwise (the PX4/ArduPilot "quad X" numbering).
- hexa: six arms at +-30, +-90, +-150 degrees, spins alternating around the frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

CCW = 1
CW = -1

#: frame -> ((arm angle in degrees, spin), ...) in rotor-number order
LAYOUTS: dict[str, tuple[tuple[float, int], ...]] = {
    "quad_plus": ((0.0, CW), (180.0, CW), (-90.0, CCW), (90.0, CCW)),
    "quad_x": ((-45.0, CCW), (135.0, CCW), (45.0, CW), (-135.0, CW)),
    "hexa": ((-90.0, CW), (90.0, CCW), (30.0, CW), (-150.0, CCW), (-30.0, CCW), (150.0, CW)),
}


class MixerError(ValueError):
    """A rotor layout that cannot produce every axis independently."""


@dataclass(frozen=True)
class Rotor:
    """One rotor: position in base_link (FLU, metres) and spin (+1 CCW, -1 CW from above)."""

    x_m: float
    y_m: float
    spin: int


def rotor_layout(frame: str, arm_length_m: float) -> tuple[Rotor, ...]:
    if frame not in LAYOUTS:
        raise MixerError(f"unknown frame {frame!r} (known: {', '.join(LAYOUTS)})")
    if not arm_length_m > 0:
        raise MixerError(f"arm length must be positive, got {arm_length_m}")
    return tuple(Rotor(arm_length_m * math.cos(math.radians(a)),
                       arm_length_m * math.sin(math.radians(a)), spin)
                 for a, spin in LAYOUTS[frame])


def allocation_matrix(rotors: tuple[Rotor, ...], torque_to_thrust_m: float) -> np.ndarray:
    """B (4 x n): rotor thrusts [N] -> [F_z N, M_x N m, M_y N m, M_z N m] in base_link."""
    return np.array([[1.0] * len(rotors),
                     [r.y_m for r in rotors],
                     [-r.x_m for r in rotors],
                     [-r.spin * torque_to_thrust_m for r in rotors]])


class Mixer:
    """Desired collective thrust and body moments -> per-rotor thrusts within limits.

    Saturation (no installed library does multirotor desaturation, so it is written here):
    roll/pitch have priority over collective thrust, which has priority over yaw. The
    roll/pitch part is scaled down only if its spread exceeds the rotor range, the
    collective is shifted to fit it, and the yaw part is scaled by the largest factor that
    keeps every rotor within [min, max].
    """

    def __init__(self, rotors: tuple[Rotor, ...], torque_to_thrust_m: float) -> None:
        self.rotors = rotors
        self.allocation = allocation_matrix(rotors, torque_to_thrust_m)
        if np.linalg.matrix_rank(self.allocation) < 4:
            raise MixerError("the rotor layout cannot control thrust, roll, pitch and yaw "
                             "independently (allocation matrix rank < 4)")
        self.matrix = np.linalg.pinv(self.allocation)  # n x 4
        # plain-Python rows (thrust, roll, pitch, yaw gain per rotor): the mixer runs at the
        # control rate, where numpy's per-call overhead on 6-element arrays costs more than
        # the arithmetic
        self._rows = [tuple(float(v) for v in row) for row in self.matrix]

    @property
    def rotor_count(self) -> int:
        return len(self.rotors)

    def wrench(self, thrusts_n: list[float]) -> tuple[float, float, float, float]:
        """[F_z, M_x, M_y, M_z] the rotor thrusts produce (base_link)."""
        return tuple(float(v) for v in self.allocation @ np.asarray(thrusts_n, float))

    def mix(self, thrust_n: float, mx_n_m: float, my_n_m: float, mz_n_m: float,
            min_n: float, max_n: float) -> list[float]:
        """Rotor thrusts [N] in [min_n, max_n] realising the wrench as well as they can."""
        rows = self._rows
        rp = [r * mx_n_m + p * my_n_m for _, r, p, _ in rows]
        high, low = max(rp), min(rp)
        span = max_n - min_n
        if high - low > span:  # attitude alone does not fit: scale it down
            scale = span / (high - low)
            rp = [v * scale for v in rp]
        u = [t * thrust_n + v for (t, _, _, _), v in zip(rows, rp, strict=True)]
        high, low = max(u), min(u)
        shift = max_n - high if high > max_n else (min_n - low if low < min_n else 0.0)
        k = 1.0
        out = []
        for (_, _, _, y), ui in zip(rows, u, strict=True):
            ui += shift
            yi = y * mz_n_m
            if yi > 0 and ui + k * yi > max_n:
                k = max(0.0, (max_n - ui) / yi)
            elif yi < 0 and ui + k * yi < min_n:
                k = max(0.0, (min_n - ui) / yi)
            out.append(ui)
        return [min(max_n, max(min_n, ui + k * y * mz_n_m))
                for ui, (_, _, _, y) in zip(out, rows, strict=True)]
