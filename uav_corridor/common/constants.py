"""Physical constants: the one home of each (every module imports them from here)."""

from __future__ import annotations

#: Standard gravity [m/s^2] (CGPM 1901, ISO 80000-3). The simulator's world, the platform's
#: weight, the controller's hover thrust and the observer's known input all use this value.
GRAVITY_M_S2: float = 9.80665
