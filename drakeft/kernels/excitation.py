"""The Fourier excitation's numba kernel: q, qdot, qddot of the series at one time.

Layer: numerics. Imports numpy, numba and math only.
"""

import math

import numba

__all__ = ["fourier_evaluate"]


@numba.njit(cache=True)
def fourier_evaluate(a, b, offset, w, t, out):  # pragma: no cover
    """out[0] = q, out[1] = qdot, out[2] = qddot at time t (see module docstring)."""
    n, num = a.shape
    for i in range(n):
        q = offset[i]
        qd = 0.0
        qdd = 0.0
        for k in range(num):
            s = math.sin(w[k] * t)
            c = math.cos(w[k] * t)
            q += (a[i, k] * s - b[i, k] * c) / w[k]
            qd += a[i, k] * c + b[i, k] * s
            qdd += w[k] * (b[i, k] * c - a[i, k] * s)
        out[0, i] = q
        out[1, i] = qd
        out[2, i] = qdd
