"""The payload estimate's information-metric projection on the pseudo-inertia
cone, compiled (issue 23; drakeft.payload.estimator.weighted_projection is the
numpy reference it reproduces).

Layer: kernels (numpy, numba, math only).

    min (x - phi)^T W (x - phi)  subject to  P(x) >= 0,

solved over P = L L^T (L lower triangular, 10 entries) by damped Gauss-Newton
from the Frobenius projection (its zero eigenvalues lifted to 1e-6 x the
largest), or from ``start`` when its cost is lower, keeping an iterate only
when it lowers the cost. phi order: m, h = m c (3), I_o (ixx, ixy, ixz, iyy,
iyz, izz).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from drakeft.kernels.laws import symmetric_eigh
from drakeft.kernels.linalg import cholesky, cholesky_solve

__all__ = ["weighted_projection_kernel"]

_ROW = np.array([0, 1, 1, 2, 2, 2, 3, 3, 3, 3])  # np.tril_indices(4)
_COL = np.array([0, 0, 1, 0, 1, 2, 0, 1, 2, 3])


@njit(cache=True, inline="always")
def _pseudo(phi, P):
    half = 0.5 * (phi[4] + phi[7] + phi[9])
    P[0, 0] = half - phi[4]
    P[1, 1] = half - phi[7]
    P[2, 2] = half - phi[9]
    P[0, 1] = P[1, 0] = -phi[5]
    P[0, 2] = P[2, 0] = -phi[6]
    P[1, 2] = P[2, 1] = -phi[8]
    for i in range(3):
        P[i, 3] = P[3, i] = phi[1 + i]
    P[3, 3] = phi[0]


@njit(cache=True, inline="always")
def _phi(P, out):
    """phi of the symmetric part of P."""
    t = P[0, 0] + P[1, 1] + P[2, 2]
    out[0] = P[3, 3]
    for i in range(3):
        out[1 + i] = 0.5 * (P[i, 3] + P[3, i])
    out[4] = t - P[0, 0]
    out[5] = -0.5 * (P[0, 1] + P[1, 0])
    out[6] = -0.5 * (P[0, 2] + P[2, 0])
    out[7] = t - P[1, 1]
    out[8] = -0.5 * (P[1, 2] + P[2, 1])
    out[9] = t - P[2, 2]


@njit(cache=True)
def _llt(L, P):
    for i in range(4):
        for j in range(4):
            t = 0.0
            for k in range(4):
                t += L[i, k] * L[j, k]
            P[i, j] = t


@njit(cache=True)
def _quad(W, r):
    t = 0.0
    for i in range(10):
        u = 0.0
        for j in range(10):
            u += W[i, j] * r[j]
        t += r[i] * u
    return t


@njit(cache=True)
def _cost(L, phi, W, r, P):
    _llt(L, P)
    _phi(P, r)
    for i in range(10):
        r[i] -= phi[i]
    return _quad(W, r)


@njit(cache=True)
def weighted_projection_kernel(phi, W_in, iterations, start, use_start):
    """(x (10,), moved, L (4, 4)): see the module docstring. ``start``: a
    lower-triangular (4, 4) factor, used when ``use_start`` and cheaper.
    Eigen-decomposition by Jacobi rotations and loop products (numba's
    np.linalg needs scipy)."""
    P = np.empty((4, 4))
    _pseudo(phi, P)
    w, V = symmetric_eigh(P)
    if w[0] >= 0.0:
        return phi.copy(), False, np.zeros((4, 4))
    top = max(w[3], 1e-12)
    P0 = np.zeros((4, 4))
    for i in range(4):
        for j in range(4):
            t = 0.0
            for k in range(4):
                t += V[i, k] * max(w[k], 1e-6 * top) * V[j, k]
            P0[i, j] = t
    L = np.zeros((4, 4))
    cholesky(P0, L, 0.0)
    W = np.empty((10, 10))
    tr = 0.0
    for i in range(10):
        for j in range(10):
            W[i, j] = 0.5 * (W_in[i, j] + W_in[j, i])
        tr += W[i, i]
    for i in range(10):
        W[i, i] += 1e-12 * max(1.0, tr)
    trW = 0.0
    for i in range(10):
        trW += W[i, i]
    r = np.empty(10)
    cost = _cost(L, phi, W, r, P)
    if use_start:
        r0 = np.empty(10)
        c0 = _cost(start, phi, W, r0, P)
        if c0 < cost:
            L[:, :] = start
            r[:] = r0
            cost = c0
    mu = 1e-6 * trW
    J = np.empty((10, 10))
    JW = np.empty((10, 10))
    A = np.empty((10, 10))
    LA = np.zeros((10, 10))
    g = np.empty(10)
    step = np.empty(10)
    dP = np.empty((4, 4))
    col = np.empty(10)
    r_new = np.empty(10)
    L_new = np.empty((4, 4))
    for _ in range(iterations):
        for j in range(10):
            a, c = _ROW[j], _COL[j]
            dP[:, :] = 0.0
            for b in range(4):
                dP[a, b] += L[b, c]
                dP[b, a] += L[b, c]
            _phi(dP, col)
            for i in range(10):
                J[i, j] = col[i]
        for i in range(10):  # JW = J^T W
            for j in range(10):
                t = 0.0
                for k in range(10):
                    t += J[k, i] * W[k, j]
                JW[i, j] = t
        for i in range(10):
            for j in range(10):
                t = 0.0
                for k in range(10):
                    t += JW[i, k] * J[k, j]
                A[i, j] = t
            t = 0.0
            for k in range(10):
                t += JW[i, k] * r[k]
            g[i] = -t
        if cholesky(A, LA, mu) < 0.0:
            mu *= 10.0
            continue
        cholesky_solve(LA, g, step)
        L_new[:, :] = L
        for j in range(10):
            L_new[_ROW[j], _COL[j]] += step[j]
        c_new = _cost(L_new, phi, W, r_new, P)
        if c_new < cost:
            L[:, :] = L_new
            r[:] = r_new
            cost = c_new
            mu *= 0.3
        else:
            mu *= 10.0
    _llt(L, P)
    x = np.empty(10)
    _phi(P, x)
    return x, True, L
