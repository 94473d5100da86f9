"""Argument check shared by the kinematic chains.

Layer: numerics (numpy only).
"""

from __future__ import annotations

import numpy as np

__all__ = ["as_vector"]


def as_vector(name: str, value, n: int) -> np.ndarray:
    if np.iscomplexobj(value):
        raise ValueError(f"{name} must be real, got a complex array")
    try:
        v = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be {n} numbers, got {str(value)[:80]}") from None
    if v.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {v.shape}")
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{name} has non-finite entries: {v}")
    return v
