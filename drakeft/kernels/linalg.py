"""Small numba linear-algebra kernels: the one linear-algebra module of drakeft.

Layer: kernels (no pydrake). Every kernel works in caller-provided workspaces and
allocates nothing. The kernels that call these (drakeft.kernels.estimators,
finite_time, natural, smoothing, log_regressor, and through
drakeft.kernels.finite_time.ft_update the fused paper block) inline them; numba's
cache is keyed by the source of every kernel file (drakeft._kernel_cache), so an
edit here recompiles them.

Besides the general kernels: named specialisations (``cholesky4``,
``inverse_from_cholesky4`` for the natural law's 4 x 4 blocks,
``cholesky_solve_inplace`` for the local polynomial fit), kept apart where a
general kernel would change a bit, and the numpy helpers of the batch solvers
(``joint_normal_equations``, ``weighted_normal_equations``,
``jacobi_scaled_cholesky_solve``,
``jacobi_scaled_ridge_solve``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = [
    "accumulate_information",
    "all_finite",
    "cholesky",
    "cholesky4",
    "cholesky_solve",
    "cholesky_solve_inplace",
    "inverse_from_cholesky4",
    "jacobi_scaled_cholesky_solve",
    "jacobi_scaled_ridge_solve",
    "joint_normal_equations",
    "min_eigenvalue",
    "weighted_normal_equations",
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


# ---- named specialisations (kept apart from the general kernels above because
# merging them would change the floating-point result or the allocation-free
# contract of their callers) --------------------------------------------------


@njit(cache=True, inline="always")
def cholesky4(A, L):  # pragma: no cover
    """Lower Cholesky factor of the symmetric 4 x 4 A into L; False if A is not
    numerically positive definite (a pivot <= 0 or not finite)."""
    for i in range(4):
        for j in range(4):
            L[i, j] = 0.0
    for j in range(4):
        s = A[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not (s > 0.0) or not math.isfinite(s):
            return False
        d = math.sqrt(s)
        L[j, j] = d
        for i in range(j + 1, 4):
            t = A[i, j]
            for k in range(j):
                t -= L[i, k] * L[j, k]
            L[i, j] = t / d
    return True


@njit(cache=True, inline="always")
def inverse_from_cholesky4(L, out, tmp):  # pragma: no cover
    """out = (L L^T)^-1 from the lower Cholesky factor L; tmp (4, 4) scratch."""
    # tmp = L^-1 (lower triangular)
    for j in range(4):
        for i in range(4):
            tmp[i, j] = 0.0
        tmp[j, j] = 1.0 / L[j, j]
        for i in range(j + 1, 4):
            s = 0.0
            for k in range(j, i):
                s -= L[i, k] * tmp[k, j]
            tmp[i, j] = s / L[i, i]
    for i in range(4):
        for j in range(i, 4):
            s = 0.0
            for k in range(j, 4):
                s += tmp[k, i] * tmp[k, j]
            out[i, j] = s
            out[j, i] = s


@njit(cache=True)
def cholesky_solve_inplace(G, R):  # pragma: no cover
    """R <- G^-1 R for a small symmetric positive definite G (G is overwritten
    with its Cholesky factor in the lower triangle)."""
    m = G.shape[0]
    for j in range(m):
        s = G[j, j]
        for k in range(j):
            s -= G[j, k] * G[j, k]
        d = np.sqrt(s)
        G[j, j] = d
        for i in range(j + 1, m):
            s = G[i, j]
            for k in range(j):
                s -= G[i, k] * G[j, k]
            G[i, j] = s / d
    for c in range(R.shape[1]):
        for i in range(m):
            s = R[i, c]
            for k in range(i):
                s -= G[i, k] * R[k, c]
            R[i, c] = s / G[i, i]
        for i in range(m - 1, -1, -1):
            s = R[i, c]
            for k in range(i + 1, m):
                s -= G[k, i] * R[k, c]
            R[i, c] = s / G[i, i]


# ---- numpy helpers of the batch solvers (LAPACK through numpy, not numba) -----


def joint_normal_equations(Y: np.ndarray, y: np.ndarray):
    """Per joint j, G_j = sum_k Y_kj^T Y_kj and b_j = sum_k Y_kj^T y_kj, from
    the stacked regressor Y (K, n, p) and measurements y (K, n): (G (n, p, p),
    b (n, p)), the information of the batch least-squares fits."""
    _, n, p = Y.shape
    G = np.empty((n, p, p))
    b = np.empty((n, p))
    for j in range(n):
        Yj = np.ascontiguousarray(Y[:, j, :])
        G[j] = Yj.T @ Yj
        b[j] = Yj.T @ y[:, j]
    return G, b


def weighted_normal_equations(G: np.ndarray, b: np.ndarray, w: np.ndarray):
    """(A, r) = (sum_j w_j G_j, sum_j w_j b_j) from per-joint normal equations
    G (n, p, p), b (n, p) and weights w (n,)."""
    return np.tensordot(w, G, axes=1), w @ b


def _jacobi_diagonal(A: np.ndarray) -> np.ndarray:
    d = np.sqrt(np.diag(A))
    d[d == 0.0] = 1.0
    return d


def jacobi_scaled_cholesky_solve(A: np.ndarray, r: np.ndarray) -> np.ndarray:
    """A^-1 r for the symmetric positive definite A, by numpy's Cholesky factor
    of the Jacobi-scaled D^-1 A D^-1 (D = sqrt diag A; zero diagonals taken as 1)
    and two triangular solves."""
    d = _jacobi_diagonal(A)
    L = np.linalg.cholesky(A / d[:, None] / d[None, :])
    y = np.linalg.solve(L, r / d)
    return np.linalg.solve(L.T, y) / d


def jacobi_scaled_ridge_solve(A: np.ndarray, r: np.ndarray, ridge: float):
    """(A + ridge D^2)^-1 r: the Jacobi-scaled D^-1 A D^-1 plus ridge on its
    diagonal, solved by numpy (LU), for systems that may be rank deficient."""
    d = _jacobi_diagonal(A)
    As = A / d[:, None] / d[None, :]
    As[np.diag_indices_from(As)] += ridge
    return np.linalg.solve(As, r / d) / d
