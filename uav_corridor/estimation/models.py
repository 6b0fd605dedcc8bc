"""The per-axis motion model both estimators share: a chain of integrators with a
piecewise-constant known input (the commanded acceleration), over one prediction interval.

Per axis, x = [p, v] (order 2) or [p, v, a] (order 3); over dt,
    Phi(dt) = [[1, dt, dt^2/2], [0, 1, dt], [0, 0, 1]] (top-left block for order 2),
    Gamma(dt) = [dt^2/2, dt, 0]   (the input enters as acceleration, never the a state).
An interval split into segments (d_i, u_i) where the command changed propagates as
    x(T) = Phi(T) x(0) + sum_i Phi(r_i) Gamma(d_i) u_i,   r_i = time left after segment i,
which is exact for piecewise-constant input and costs one matrix product per segment.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

#: (duration_s, world acceleration (3,) or None where no usable command)
Segment = tuple[float, np.ndarray | None]


def integrator_chain(order: int, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Phi (order x order) and Gamma (order,) of the per-axis model over dt_s."""
    if order == 2:
        return np.array([[1.0, dt_s], [0.0, 1.0]]), np.array([0.5 * dt_s ** 2, dt_s])
    return (np.array([[1.0, dt_s, 0.5 * dt_s ** 2], [0.0, 1.0, dt_s], [0.0, 0.0, 1.0]]),
            np.array([0.5 * dt_s ** 2, dt_s, 0.0]))


def input_response(order: int, segments: Sequence[Segment]) -> np.ndarray | None:
    """State increment (order, 3) the inputs cause over the whole interval, or None if no
    segment has an input. Segment i (duration d_i, then r_i left of the interval) adds
    Phi(r_i) Gamma(d_i) u_i = [d_i^2/2 + r_i d_i, d_i, 0] u_i: one product for all."""
    used = [(d, a) for d, a in segments if a is not None]
    if not used:
        return None
    durations = np.array([d for d, _ in segments], float)
    left = durations.sum() - np.cumsum(durations)
    has = np.array([a is not None for _, a in segments])
    d, r = durations[has], left[has]
    coef = np.column_stack([0.5 * d * d + r * d, d, np.zeros_like(d)])[:, :order]
    return coef.T @ np.array([a for _, a in used], float)


def input_fraction(segments: Sequence[Segment]) -> float:
    """Share of the interval's time during which a command was the input (0..1)."""
    total = sum(d for d, _ in segments)
    with_input = sum(d for d, a in segments if a is not None)
    return with_input / total if total > 0 else 0.0
