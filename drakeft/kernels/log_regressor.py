"""Kernels of drakeft.identification.online.FilteredLogRegressor: the midpoint of
the last two samples of a replayed log, and the low-pass step of its regressor
and torque (the regressor itself is drakeft.dynamics.acceleration_kernel, called
between the two).

Layer: kernels (numpy, numba and math only). State x = [t_prev, valid, q, v,
tau (previous sample), S_f (N P), tau_f (N), rejected samples].
"""

from __future__ import annotations

import numpy as np
from numba import njit

from drakeft.kernels.linalg import all_finite

__all__ = ["log_filter_step", "log_midpoint"]


@njit(cache=True)
def log_midpoint(x, q, v, h, qm, vm, am):  # pragma: no cover
    """qm, vm = the means of the sample (q, v) and the previous one in x, am =
    the difference quotient of v over h."""
    n = q.shape[0]
    for i in range(n):
        qm[i] = 0.5 * (q[i] + x[2 + i])
        vm[i] = 0.5 * (v[i] + x[2 + n + i])
        am[i] = (v[i] - x[2 + n + i]) / h


@njit(cache=True)
def log_filter_step(x, v, tau, alpha, jm, coulomb, cols, Y):  # pragma: no cover
    """The filter step on x in place from the midpoint regressor Y: its Coulomb
    columns (``coulomb``: their first index, or -1) replaced by the mean of the
    endpoint values, gathered at the base columns ``cols``. Returns False (x
    unchanged) if tau is not finite."""
    n = v.shape[0]
    p = cols.shape[0]
    if not all_finite(tau):
        return False
    if coulomb >= 0:
        # the mean of the endpoint values, as tau_m: tanh(v / v_c) is far from
        # linear over one step near v = 0
        vs = jm[4]
        for i in range(n):
            Y[i, coulomb + i] = 0.5 * (np.tanh(v[i] / vs) + np.tanh(x[2 + n + i] / vs))
    b = 1.0 - alpha
    s0 = 2 + 3 * n
    for i in range(n):
        for j in range(p):
            k = s0 + i * p + j
            x[k] = alpha * x[k] + b * Y[i, cols[j]]
        k = s0 + n * p + i
        x[k] = alpha * x[k] + b * 0.5 * (tau[i] + x[2 + 2 * n + i])
    return True
