"""Kernels of the natural adaptive law on 4 x 4 pseudo-inertias (Lee, Kwon and
Park 2018; the math is in drakeft.online.natural's docstring).

Layer: kernels (numpy, numba and math only). In place, no allocation.
"""

from __future__ import annotations

import math

from numba import njit

from drakeft.kernels.linalg import cholesky4, inverse_from_cholesky4

__all__ = [
    "HALVINGS",
    "dual_into",
    "dual_link",
    "exp_step_link",
    "jacobi_eigh4",
    "link_duals",
    "natural_step_kernel",
    "natural_update_kernel",
    "parameters_into",
    "pseudo_inertia_check",
]

HALVINGS = 30


@njit(cache=True)
def dual_into(y, B):  # pragma: no cover
    for i in range(y.shape[0]):
        dual_link(y[i], B[i])


@njit(cache=True, inline="always")
def dual_link(y, B):  # pragma: no cover
    # y . phi = y0 m + y1:4 . h + y4 (Syy + Szz) - y5 Sxy - y6 Sxz
    #           + y7 (Sxx + Szz) - y8 Syz + y9 (Sxx + Syy)
    B[0, 0] = y[7] + y[9]
    B[1, 1] = y[4] + y[9]
    B[2, 2] = y[4] + y[7]
    B[0, 1] = B[1, 0] = -0.5 * y[5]
    B[0, 2] = B[2, 0] = -0.5 * y[6]
    B[1, 2] = B[2, 1] = -0.5 * y[8]
    for a in range(3):
        B[a, 3] = B[3, a] = 0.5 * y[1 + a]
    B[3, 3] = y[0]


@njit(cache=True, inline="always")
def jacobi_eigh4(A, w, V):  # pragma: no cover
    """Eigen-decomposition of the symmetric 4 x 4 A (destroyed): A = V diag(w) V^T
    by cyclic Jacobi rotations (converges quadratically; at most 12 sweeps)."""
    for i in range(4):
        for j in range(4):
            V[i, j] = 1.0 if i == j else 0.0
    for _sweep in range(12):
        off = 0.0
        diag = 0.0
        for p in range(4):
            diag += A[p, p] * A[p, p]
            for q in range(p + 1, 4):
                off += A[p, q] * A[p, q]
        if off <= 1e-32 * diag or off == 0.0:
            break
        for p in range(3):
            for q in range(p + 1, 4):
                apq = A[p, q]
                if apq == 0.0:
                    continue
                theta = (A[q, q] - A[p, p]) / (2.0 * apq)
                t = (1.0 if theta >= 0.0 else -1.0) / (
                    abs(theta) + math.sqrt(theta * theta + 1.0)
                )
                cs = 1.0 / math.sqrt(t * t + 1.0)
                sn = t * cs
                for k in range(4):
                    akp = A[k, p]
                    akq = A[k, q]
                    A[k, p] = cs * akp - sn * akq
                    A[k, q] = sn * akp + cs * akq
                for k in range(4):
                    apk = A[p, k]
                    aqk = A[q, k]
                    A[p, k] = cs * apk - sn * aqk
                    A[q, k] = sn * apk + cs * aqk
                for k in range(4):
                    vkp = V[k, p]
                    vkq = V[k, q]
                    V[k, p] = cs * vkp - sn * vkq
                    V[k, q] = sn * vkp + cs * vkq
    for i in range(4):
        w[i] = A[i, i]


@njit(cache=True, inline="always")
def exp_step_link(P, B, c, max_log, L, A, V, E, w, out):  # pragma: no cover
    """out = L expm(-c L^T B L) L^T for P = L L^T; returns 0, or 1 if the step
    was shortened by max_log, or -1 if P is not positive definite."""
    if not cholesky4(P, L):
        return -1
    # A = L^T B L
    for i in range(4):
        for j in range(4):
            s = 0.0
            for k in range(4):
                s += B[i, k] * L[k, j]
            E[i, j] = s  # B L
    for i in range(4):
        for j in range(i, 4):
            s = 0.0
            for k in range(4):
                s += L[k, i] * E[k, j]
            A[i, j] = s
            A[j, i] = s
    jacobi_eigh4(A, w, V)
    big = 0.0
    for i in range(4):
        big = max(big, abs(w[i]))
    status = 0
    if c * big > max_log:
        c = max_log / big
        status = 1
    for i in range(4):
        w[i] = math.exp(-c * w[i])
    # E = V diag(w) V^T, then out = L E L^T
    for i in range(4):
        for j in range(i, 4):
            s = 0.0
            for k in range(4):
                s += V[i, k] * w[k] * V[j, k]
            E[i, j] = s
            E[j, i] = s
    for i in range(4):
        for j in range(4):
            s = 0.0
            for k in range(i + 1):
                s += L[i, k] * E[k, j]
            A[i, j] = s  # L E
    for i in range(4):
        for j in range(i, 4):
            s = 0.0
            for k in range(j + 1):
                s += A[i, k] * L[j, k]
            out[i, j] = s
            out[j, i] = s
    return status


@njit(cache=True)
def natural_step_kernel(P, B, c, max_log, mirror, work, status):  # pragma: no cover
    """One step of the natural law for every link, in place on P (N, 4, 4).

    B (N, 4, 4) the duals of the links' regressor terms, c (N,) = h / gamma_i,
    max_log the step-length cap, mirror 1 for the mirror step (exponential
    otherwise), work (8, 4, 4) scratch, status (3,) counters incremented by
    [shortened steps, halvings or mirror fallbacks, held links]. A link whose P
    is not positive definite on entry is held. Returns the number of held links.
    """
    L, A, V, E = work[0], work[1], work[2], work[3]
    Q, T, out = work[4], work[5], work[6]
    w = work[7, 0]
    held = 0
    for i in range(P.shape[0]):
        Pi = P[i]
        Bi = B[i]
        if mirror:
            if cholesky4(Pi, L):
                inverse_from_cholesky4(L, Q, T)  # Q = P^-1
                for a in range(4):
                    for b in range(4):
                        Q[a, b] += c[i] * Bi[a, b]
                if cholesky4(Q, L):
                    inverse_from_cholesky4(L, out, T)
                    if cholesky4(out, T):
                        for a in range(4):
                            for b in range(4):
                                Pi[a, b] = out[a, b]
                        continue
            status[1] += 1
        ci = c[i]
        done = False
        for _k in range(HALVINGS + 1):
            code = exp_step_link(Pi, Bi, ci, max_log, L, A, V, E, w, out)
            if code < 0:
                break
            if code == 1:
                status[0] += 1
            if cholesky4(out, T):
                for a in range(4):
                    for b in range(4):
                        Pi[a, b] = out[a, b]
                done = True
                break
            status[1] += 1
            ci *= 0.5
        if not done:
            status[2] += 1
            held += 1
    return held


@njit(cache=True)
def link_duals(S, s, cols_per_link, y, B):  # pragma: no cover
    """y (N, 10) = per link, S[:, 10 i: 10 i + 10]^T s; B (N, 4, 4) its duals.
    S (n_joints, 10 N) the Slotine-Li regressor, s (n_joints,)."""
    n = S.shape[0]
    for i in range(y.shape[0]):
        for k in range(10):
            acc = 0.0
            col = cols_per_link * i + k
            for r in range(n):
                acc += S[r, col] * s[r]
            y[i, k] = acc
        dual_link(y[i], B[i])


@njit(cache=True)
def natural_update_kernel(
    S, s, P, c, max_log, mirror, y, B, work, status
):  # pragma: no cover
    """The whole per-sample update: y_i = S_i^T s, B_i = dual(y_i), then
    natural_step_kernel. Returns the number of held links."""
    link_duals(S, s, 10, y, B)
    return natural_step_kernel(P, B, c, max_log, mirror, work, status)


@njit(cache=True)
def parameters_into(P, out):  # pragma: no cover
    """out (N, 10) = the standard parameters of the pseudo-inertias P (N, 4, 4)
    (drakeft.online.natural.phi_from_pseudo_inertia, symmetric P)."""
    for i in range(P.shape[0]):
        S = P[i]
        tr = S[0, 0] + S[1, 1] + S[2, 2]
        o = out[i]
        o[0] = S[3, 3]
        o[1] = S[0, 3]
        o[2] = S[1, 3]
        o[3] = S[2, 3]
        o[4] = tr - S[0, 0]
        o[5] = -S[0, 1]
        o[6] = -S[0, 2]
        o[7] = tr - S[1, 1]
        o[8] = -S[1, 2]
        o[9] = tr - S[2, 2]


@njit(cache=True)
def pseudo_inertia_check(P, work):  # pragma: no cover
    """(the smallest eigenvalue of any P_i, the number of P_i without a
    Cholesky factor) for P (N, 4, 4); work (4, 4, 4) scratch. The eigenvalues
    by Jacobi rotations (relative accuracy on positive definite matrices,
    however ill-conditioned)."""
    L, A, V = work[0], work[1], work[2]
    w = work[3, 0]
    bad = 0
    smallest = math.inf
    for i in range(P.shape[0]):
        if not cholesky4(P[i], L):
            bad += 1
        for a in range(4):
            for b in range(4):
                A[a, b] = P[i, a, b]
        jacobi_eigh4(A, w, V)
        for a in range(4):
            smallest = min(smallest, w[a])
    return smallest, bad
