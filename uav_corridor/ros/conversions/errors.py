"""The error of every conversion, and the finiteness check they share."""

from __future__ import annotations

import numpy as np


class MessageConversionError(ValueError):
    """A message that cannot be turned into a core type (bad encoding, size, values)."""


def require_finite(values: np.ndarray, what: str) -> np.ndarray:
    """`values` unchanged, or MessageConversionError naming `what` if any is NaN or inf."""
    if not np.all(np.isfinite(values)):
        raise MessageConversionError(f"non-finite {what}")
    return values
