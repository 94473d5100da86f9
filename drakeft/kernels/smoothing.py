"""Kernels of the log smoothers of drakeft.identification: the biquad cascade
of the zero-phase Butterworth filter and the local polynomial fit on irregular
stamps.

Layer: kernels (numpy, numba and math only).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from drakeft.kernels.linalg import cholesky_solve_inplace

__all__ = ["local_polynomial_kernel", "sosfilt_inplace"]


@njit(cache=True)
def sosfilt_inplace(sos, x, backward):  # pragma: no cover
    """x (K, C) <- the cascade of biquads (direct form II transposed) run
    forward (or backward) along K, each section started in its steady state
    for the first sample it sees (DC gain 1)."""
    K, C = x.shape
    z1 = np.empty(C)
    z2 = np.empty(C)
    for s in range(sos.shape[0]):
        b0, b1, b2 = sos[s, 0], sos[s, 1], sos[s, 2]
        a1, a2 = sos[s, 4], sos[s, 5]
        g = (b0 + b1 + b2) / (1.0 + a1 + a2)
        k0 = K - 1 if backward else 0
        for c in range(C):
            x0 = x[k0, c]
            z2[c] = (b2 - a2 * g) * x0
            z1[c] = (b1 - a1 * g) * x0 + z2[c]
        for i in range(K):
            k = K - 1 - i if backward else i
            for c in range(C):
                xi = x[k, c]
                y = b0 * xi + z1[c]
                z1[c] = b1 * xi - a1 * y + z2[c]
                z2[c] = b2 * xi - a2 * y
                x[k, c] = y


@njit(cache=True)
def local_polynomial_kernel(t, Y, half_width, degree, out):  # pragma: no cover
    """out[d, k, :] = d-th derivative (d = 0, 1, 2) at t[k] of the least-squares
    polynomial of ``degree`` through the samples within +-half_width of t[k]."""
    K, n = Y.shape
    m = degree + 1
    G = np.empty((m, m))
    R = np.empty((m, n))
    pw = np.empty(2 * m)
    lo = 0
    hi = 0
    for k in range(K):
        while t[k] - t[lo] > half_width:
            lo += 1
        while hi + 1 < K and t[hi + 1] - t[k] <= half_width:
            hi += 1
        a, b = lo, hi
        while b - a + 1 < m + 2:  # too few samples (ends, gaps): widen
            if a > 0:
                a -= 1
            if b - a + 1 < m + 2 and b + 1 < K:
                b += 1
            if a == 0 and b == K - 1:
                break
        G[:, :] = 0.0
        R[:, :] = 0.0
        s = half_width
        for j in range(a, b + 1):
            x = (t[j] - t[k]) / s
            p = 1.0
            for e in range(2 * m):
                pw[e] = p
                p *= x
            for r in range(m):
                for c in range(m):
                    G[r, c] += pw[r + c]
                for c in range(n):
                    R[r, c] += pw[r] * Y[j, c]
        cholesky_solve_inplace(G, R)
        coef = R
        for c in range(n):
            out[0, k, c] = coef[0, c]
            out[1, k, c] = coef[1, c] / s if m > 1 else 0.0
            out[2, k, c] = 2.0 * coef[2, c] / (s * s) if m > 2 else 0.0
