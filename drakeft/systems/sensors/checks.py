"""Argument checks shared by the sensor blocks (ValueError with the offending
value, as the blocks' constructors raise).

Layer: systems (numpy only).
"""

import math

import numpy as np

__all__ = [
    "check_num_joints",
    "check_seed",
    "check_steps",
    "check_time_step",
    "check_vector",
]


def check_seed(seed) -> int:
    if isinstance(seed, bool) or int(seed) != seed or not 0 <= int(seed) < 2**63:
        raise ValueError(f"seed must be an integer in [0, 2^63), got {seed!r}")
    return int(seed)


def check_vector(name: str, value, size: int, nonnegative: bool = True) -> np.ndarray:
    """A scalar broadcast to (size,) or a (size,) list; finite (and >= 0)."""
    v = np.asarray(value, dtype=float)
    if v.ndim == 0:
        v = np.full(size, float(v))
    if v.shape != (size,):
        raise ValueError(
            f"{name} must be a number or have {size} entries, got {v.shape[0]}"
        )
    if not np.all(np.isfinite(v)) or (nonnegative and np.any(v < 0)):
        bound = "finite and >= 0" if nonnegative else "finite"
        raise ValueError(f"{name} must be {bound}, got {v.tolist()}")
    return v


def check_num_joints(value) -> int:
    """N, a positive integer (ValueError otherwise)."""
    if isinstance(value, bool) or int(value) != value or value < 1:
        raise ValueError(f"num_joints must be a positive integer, got {value!r}")
    return int(value)


def check_time_step(value) -> float:
    value = float(value)
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"time_step must be finite and > 0, got {value}")
    return value


def check_steps(name: str, value) -> int:
    if isinstance(value, bool) or int(value) != value or value < 0:
        raise ValueError(f"{name} must be an integer >= 0, got {value!r}")
    return int(value)
