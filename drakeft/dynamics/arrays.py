"""Argument checks shared by the regressors and the base parameters.

Layer: numerics (numpy only).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["check_output", "reject_complex"]


def reject_complex(name: str, x) -> None:
    """ValueError if x holds complex numbers (numpy would drop the imaginary
    part on a cast to float, with only a warning)."""
    if np.iscomplexobj(x):
        raise ValueError(f"{name} must be real, got a complex array")


def check_output(name: str, out: np.ndarray) -> np.ndarray:
    """ValueError if a regressor came out non-finite (overflow of huge inputs)."""
    if not math.isfinite(out.sum()):
        raise ValueError(f"{name} is not finite: the inputs are too large (overflow)")
    return out
