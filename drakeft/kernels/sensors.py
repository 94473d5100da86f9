"""The sensor models' numba kernels: the counter-based random streams
(SplitMix64) of drakeft.systems.sensors and DelayedVelocityEstimator's update.

Layer: numerics. Imports numpy, numba and math only. The streams are a
counter-based hash of (seed, sample index, channel, stream), so a sample depends
on those numbers only (see drakeft.systems.sensors.noise).
"""

import math

import numpy as np
from numba import njit

__all__ = ["delayed_velocity_step", "normal_vector", "splitmix64", "uniform"]

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_TWO_POW_M53 = 1.0 / 9007199254740992.0


@njit(cache=True)
def splitmix64(x):
    z = x + _GOLDEN
    z = (z ^ (z >> np.uint64(30))) * _MIX1
    z = (z ^ (z >> np.uint64(27))) * _MIX2
    return z ^ (z >> np.uint64(31))


@njit(cache=True)
def uniform(seed, index, channel, stream):
    """U[0, 1) number #(index, channel, stream) of the stream keyed by seed."""
    key = splitmix64(np.uint64(seed))
    key = splitmix64(key ^ np.uint64(stream))
    key = splitmix64(key ^ np.uint64(channel))
    z = splitmix64(key + np.uint64(index) * _GOLDEN)
    return float(z >> np.uint64(11)) * _TWO_POW_M53


@njit(cache=True)
def normal_vector(seed, index, size, out):
    """Standard normal sample #index (size,) by Box-Muller on two streams."""
    for i in range(size):
        u1 = 1.0 - uniform(seed, index, i, 0)  # (0, 1]
        u2 = uniform(seed, index, i, 1)
        out[i] = math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


@njit(cache=True)
def delayed_velocity_step(x, q, u, wh, n, m, first):
    """DelayedVelocityEstimator's update, in place on its state x (see the
    class for the layout); ``first``: fill the history with (q, u) instead."""
    o_count = 3 * n
    o_q = o_count + 2
    o_t = o_q + (2 * m + 1) * n
    bad = 0.0
    q_ok = True
    u_ok = True
    for i in range(n):
        if not np.isfinite(q[i]):
            q_ok = False
        if not np.isfinite(u[i]):
            u_ok = False
    if not (q_ok and u_ok):
        bad = 1.0
    if first:
        x[o_count] += bad
        for r in range(2 * m + 1):
            for i in range(n):
                x[o_q + r * n + i] = q[i] if q_ok else np.nan
        for r in range(m + 1):
            for i in range(n):
                x[o_t + r * n + i] = u[i] if u_ok else np.nan
    else:
        x[o_count] += bad
        for k in range(2 * m * n):  # shift the history one row up (oldest out)
            x[o_q + k] = x[o_q + n + k]
        for k in range(m * n):
            x[o_t + k] = x[o_t + n + k]
        for i in range(n):
            x[o_q + 2 * m * n + i] = q[i] if q_ok else np.nan
            x[o_t + m * n + i] = u[i] if u_ok else np.nan
    for i in range(n):
        x[i] = x[o_q + m * n + i]  # q_j-m
        v = 0.0
        for r in range(2 * m + 1):
            v += wh[r] * x[o_q + r * n + i]
        x[n + i] = v
        x[2 * n + i] = x[o_t + i]  # u_j-m
