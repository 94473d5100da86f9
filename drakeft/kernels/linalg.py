"""Small numba linear-algebra kernels: the one linear-algebra module of drakeft.

Layer: numerics (no pydrake). Every kernel works in caller-provided workspaces and
allocates nothing. The kernels that call these (the online estimators, and through
drakeft.online.estimators.ft_update the fused paper block) inline them; numba's
cache is keyed by the source of every kernel file (drakeft._kernel_cache), so an
edit here recompiles them.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = [
    "accumulate_information",
    "all_finite",
    "cholesky",
    "cholesky_solve",
    "min_eigenvalue",
]


@njit(cache=True)
def all_finite(x) -> bool:  # pragma: no cover
    """True if every entry of the contiguous array x is finite."""
    flat = x.ravel()
    for i in range(flat.size):
        if not math.isfinite(flat[i]):
            return False
    return True


@njit(cache=True)
def cholesky(A, L, shift=0.0) -> float:  # pragma: no cover
    """Lower Cholesky factor of A + shift I, for the symmetric (n, n) A (lower
    triangle read), into L (A is not modified).

    Returns (min diag L / max diag L)^2 (a cheap reciprocal-condition proxy), or
    -1.0 if A + shift I is not numerically positive definite (L is then garbage).
    """
    n = A.shape[0]
    dmin = np.inf
    dmax = 0.0
    for j in range(n):
        s = A[j, j] + shift
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not (s > 0.0):
            return -1.0
        d = math.sqrt(s)
        L[j, j] = d
        dmin = min(dmin, d)
        dmax = max(dmax, d)
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / d
    return (dmin / dmax) ** 2


@njit(cache=True)
def accumulate_information(U, B, S, y, decay, h) -> None:  # pragma: no cover
    """In place: U <- decay U + h S^T S (both triangles written) and
    B <- decay B + h S^T y, for the (n, p) S and (n,) y: one rectangle-rule step
    of U = int e^{-delta (t - r)} S^T S dr, B = int e^{-delta (t - r)} S^T y dr."""
    n, p = S.shape
    for i in range(p):
        for j in range(i + 1):
            s = 0.0
            for k in range(n):
                s += S[k, i] * S[k, j]
            v = decay * U[i, j] + h * s
            U[i, j] = v
            U[j, i] = v
        s = 0.0
        for k in range(n):
            s += S[k, i] * y[k]
        B[i] = decay * B[i] + h * s


@njit(cache=True)
def cholesky_solve(L, b, out) -> None:  # pragma: no cover
    """out = (L L^T)^-1 b for the (n,) b; out may alias b."""
    n = L.shape[0]
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= L[i, k] * out[k]
        out[i] = s / L[i, i]
    for i in range(n - 1, -1, -1):
        s = out[i]
        for k in range(i + 1, n):
            s -= L[k, i] * out[k]
        out[i] = s / L[i, i]


@njit(cache=True)
def min_eigenvalue(
    A, L, v, w, rtol=1e-10, max_iterations=200
) -> float:  # pragma: no cover
    """lambda_min of the symmetric positive semidefinite (n, n) A (lower triangle
    read), by inverse iteration on a Cholesky factor (L workspace), warm-started
    from v (n,), which returns the unit eigenvector estimate; w is workspace.

    Stops when the Rayleigh-quotient estimate 1 / (v^T A^-1 v) changes by less
    than rtol relative. Returns 0.0 when A is numerically singular (its Cholesky
    factorization fails or has a diagonal ratio^2 below 1e-15). No LAPACK (numba's
    np.linalg needs scipy, which drakeft does not depend on).
    """
    n = A.shape[0]
    if cholesky(A, L) < 1e-15:
        return 0.0
    # Start: the warm start plus a fixed generic vector (an exact eigenvector of
    # another eigenvalue would otherwise never leave it).
    nrm = 0.0
    for i in range(n):
        nrm += v[i] * v[i]
    nrm = math.sqrt(nrm) if (nrm > 0.0 and math.isfinite(nrm)) else 0.0
    for i in range(n):
        g = 0.3 * math.sin(1.0 + 1.618 * i) / math.sqrt(0.5 * n)
        v[i] = (v[i] / nrm if nrm > 0.0 else 0.0) + g
    nrm = 0.0
    for i in range(n):
        nrm += v[i] * v[i]
    nrm = math.sqrt(nrm)
    for i in range(n):
        v[i] /= nrm
    lam = np.inf
    for _ in range(max_iterations):
        cholesky_solve(L, v, w)
        vw = 0.0
        ww = 0.0
        for i in range(n):
            vw += v[i] * w[i]
            ww += w[i] * w[i]
        new = 1.0 / vw
        ww = math.sqrt(ww)
        for i in range(n):
            v[i] = w[i] / ww
        if abs(new - lam) <= rtol * abs(new):
            return new
        lam = new
    return lam
