"""numba kernels of the normalized adaptation laws (drakeft.laws).

The discrete steps of the kinematic law (12) and of the gradient baseline, and
the small dense helpers they use (loop matrix-vector products, a Jacobi
eigen-decomposition): numba's BLAS-backed ``@`` and ``np.linalg`` need scipy,
which drakeft does not use. drakeft.laws wraps them with input checks.

Layer: kernels. Imports numpy, numba and math only.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = [
    "gradient_step_implicit_kernel",
    "kinematic_step_implicit_kernel",
    "matTvec",
    "matvec",
    "symmetric_eigh",
]


@njit(cache=True)
def matvec(A, x):
    """A @ x with loops (numba's BLAS-backed @ needs scipy)."""
    m, n = A.shape
    y = np.zeros(m)
    for i in range(m):
        acc = 0.0
        for j in range(n):
            acc += A[i, j] * x[j]
        y[i] = acc
    return y


@njit(cache=True)
def matTvec(A, x):
    """A.T @ x with loops."""
    m, n = A.shape
    y = np.zeros(n)
    for j in range(m):
        xj = x[j]
        for i in range(n):
            y[i] += A[j, i] * xj
    return y


@njit(cache=True)
def symmetric_eigh(A):
    """Eigen-decomposition of a small symmetric matrix by cyclic Jacobi rotations.

    Returns (lam, V) with lam ascending and A = V diag(lam) V^T. Jacobi is
    accurate to rounding relative to ||A|| and costs a few microseconds for 6x6,
    without LAPACK (numba's np.linalg needs scipy, which drakeft does not use).
    """
    n = A.shape[0]
    a = A.copy()
    V = np.eye(n)
    for _sweep in range(60):
        off = 0.0
        diag = 0.0
        for i in range(n):
            diag += a[i, i] * a[i, i]
            for j in range(i + 1, n):
                off += a[i, j] * a[i, j]
        if off <= 1e-34 * diag or off == 0.0:
            break
        for p in range(n - 1):
            for q in range(p + 1, n):
                apq = a[p, q]
                if apq == 0.0:
                    continue
                tau = (a[q, q] - a[p, p]) / (2.0 * apq)
                if tau >= 0.0:
                    t = 1.0 / (tau + math.sqrt(1.0 + tau * tau))
                else:
                    t = -1.0 / (-tau + math.sqrt(1.0 + tau * tau))
                cs = 1.0 / math.sqrt(1.0 + t * t)
                sn = t * cs
                for k in range(n):
                    akp = a[k, p]
                    akq = a[k, q]
                    a[k, p] = cs * akp - sn * akq
                    a[k, q] = sn * akp + cs * akq
                for k in range(n):
                    apk = a[p, k]
                    aqk = a[q, k]
                    a[p, k] = cs * apk - sn * aqk
                    a[q, k] = sn * apk + cs * aqk
                for k in range(n):
                    vkp = V[k, p]
                    vkq = V[k, q]
                    V[k, p] = cs * vkp - sn * vkq
                    V[k, q] = sn * vkp + cs * vkq
    lam = np.empty(n)
    for i in range(n):
        lam[i] = a[i, i]
    order = np.argsort(lam)
    return lam[order], V[:, order]


@njit(cache=True)
def kinematic_step_implicit_kernel(theta, D, T, c, lam, V):
    """Kernel of drakeft.laws.kinematic_step_implicit.

    (lam, V) = eigh(D), c = h Gamma.
    """
    n = theta.shape[0]
    P = T - matvec(D, theta)
    p_norm2 = 0.0
    for i in range(n):
        if not math.isfinite(P[i]):
            return theta.copy()
        p_norm2 += P[i] * P[i]
    if p_norm2 == 0.0:
        return theta.copy()
    lam = np.maximum(lam, 0.0)
    lam_max = lam[n - 1]
    p = matTvec(V, P)
    p2 = p * p
    tol = max(lam_max, 1e-300) * 1e-13
    p_null2 = 0.0
    delta2 = 0.0
    for i in range(n):
        if lam[i] <= tol:
            p_null2 += p2[i]
        else:
            delta2 += p2[i] / (lam[i] * lam[i])
    if p_null2 <= 1e-28 * p_norm2 and lam_max > tol and delta2 <= c * c:
        # z = 0 is reachable: theta_{k+1} = theta_k + D^+ P_k.
        coef = np.zeros(n)
        for i in range(n):
            if lam[i] > tol:
                coef[i] = p[i] / lam[i]
        return theta + matvec(V, coef)
    # Moving step: solve sum p_i^2 / (s + c lam_i)^2 = 1 for s > 0 by Newton on
    # psi(s) = g(s)^(-1/2) - 1 (increasing, concave) from a lower bound.
    a = c * lam
    s_max = math.sqrt(p_norm2)
    s = max(math.sqrt(p_null2), s_max - c * lam_max, 0.0)
    for _ in range(100):
        g = 0.0
        dg = 0.0
        for i in range(n):
            den = s + a[i]
            if den > 0.0:
                r = 1.0 / den
                g += p2[i] * r * r
                dg += p2[i] * r * r * r
        if g <= 0.0:
            break
        sg = math.sqrt(g)
        psi = 1.0 / sg - 1.0
        dpsi = dg / (g * sg)
        s_new = min(s - psi / dpsi, s_max)
        if abs(s_new - s) <= 4e-16 * s_new:
            s = s_new
            break
        s = s_new
    coef = np.zeros(n)
    for i in range(n):
        den = s + a[i]
        if den > 0.0:
            coef[i] = c * p[i] / den
    return theta + matvec(V, coef)


@njit(cache=True)
def gradient_step_implicit_kernel(theta, R, y, c):
    """Kernel of drakeft.laws.gradient_step_implicit via the m x m form (m = rows of R):
    theta_{k+1} = theta_k + c R^T (I + c R R^T)^-1 (y - R theta_k)."""
    m, n = R.shape
    r = y - matvec(R, theta)
    M = np.zeros((m, m))
    for i in range(m):
        M[i, i] = 1.0
        for j in range(m):
            acc = 0.0
            for k in range(n):
                acc += R[i, k] * R[j, k]
            M[i, j] += c * acc
    # Cholesky solve of the SPD m x m system M u = r.
    L = np.zeros((m, m))
    for i in range(m):
        for j in range(i + 1):
            acc = M[i, j]
            for k in range(j):
                acc -= L[i, k] * L[j, k]
            if i == j:
                L[i, i] = math.sqrt(acc)
            else:
                L[i, j] = acc / L[j, j]
    u = np.zeros(m)
    for i in range(m):
        acc = r[i]
        for k in range(i):
            acc -= L[i, k] * u[k]
        u[i] = acc / L[i, i]
    for i in range(m - 1, -1, -1):
        acc = u[i]
        for k in range(i + 1, m):
            acc -= L[k, i] * u[k]
        u[i] = acc / L[i, i]
    return theta + c * matTvec(R, u)
