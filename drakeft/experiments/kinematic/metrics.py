"""Metrics of a kinematic run computed from its logs: Theorem 1's bound.

Layer: builders (numpy only).
"""

from __future__ import annotations

import numpy as np

__all__ = ["theorem1_bound"]


def theorem1_bound(
    t: np.ndarray, lambda_min: np.ndarray, initial_error: float, gain: float
) -> tuple[float | None, float | None, float | None]:
    """Evaluates Theorem 1's bound t_a <= ||theta_tilde(0)|| lambda_max(Gamma^-1)
    / sigma + T_e on a logged run.

    For each candidate T_e on the log grid, sigma(T_e) = min over t in
    [T_e, t_end] of lambda_min(D(t)) (so D >= sigma I holds after T_e on this
    run); returns the smallest bound over T_e and its (T_e, sigma), or Nones if
    D never becomes positive definite.
    """
    lam = np.asarray(lambda_min, float)
    t = np.asarray(t, float)
    suffix_min = np.minimum.accumulate(lam[::-1])[::-1]
    ok = suffix_min > 0
    if not np.any(ok):
        return None, None, None
    bound = np.full(t.shape, np.inf)
    bound[ok] = initial_error / (gain * suffix_min[ok]) + t[ok]
    k = int(np.argmin(bound))
    return float(bound[k]), float(t[k]), float(suffix_min[k])
