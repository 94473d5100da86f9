"""Kernels of the online dynamic-parameter estimators: gradient, RLS, composite,
DREM and concurrent learning (drakeft.online.estimators).

Layer: kernels (numpy, numba and math only). Each ``*_step`` is one sample of its
law on the law's state vector (layout: drakeft.online.estimators.base), in
caller-provided workspaces; it returns False (and counts the sample) when the
sample is rejected.
"""

from __future__ import annotations

import math

from numba import njit

from drakeft.kernels.linalg import (
    accumulate_information,
    all_finite,
    cholesky,
    cholesky_solve,
    min_eigenvalue,
)

__all__ = [
    "bound_trace",
    "composite_step",
    "concurrent_step",
    "covariance_update",
    "drem_step",
    "gradient_step",
    "matmul_into",
    "rls_step",
    "stack_information",
]


@njit(cache=True)
def gradient_step(state, h, S, y, gain, mu, A, L, r, u):  # pragma: no cover
    n, p = S.shape
    if not (math.isfinite(h) and h > 0.0 and all_finite(S) and all_finite(y)):
        state[p] += 1.0
        return False
    energy = 0.0
    for i in range(n):
        for k in range(p):
            energy += S[i, k] * S[i, k]
    c = h / (1.0 + mu * energy)
    for i in range(n):
        s = y[i]
        for k in range(p):
            s -= S[i, k] * state[k]
        r[i] = s
        for j in range(i + 1):
            s = 0.0
            for k in range(p):
                s += S[i, k] * gain[k] * S[j, k]
            A[i, j] = c * s
            A[j, i] = c * s
        A[i, i] += 1.0
    if cholesky(A, L) < 0.0:
        state[p] += 1.0
        return False
    cholesky_solve(L, r, u)
    for k in range(p):
        s = 0.0
        for i in range(n):
            s += S[i, k] * u[i]
        state[k] += c * gain[k] * s
    state[p + 1] = energy
    return True


@njit(cache=True)
def matmul_into(S, Pm, G):  # pragma: no cover
    """G = S Pm (row-major loops: Pm is read by rows)."""
    n, p = S.shape
    for i in range(n):
        for k in range(p):
            G[i, k] = 0.0
        for j in range(p):
            s = S[i, j]
            if s != 0.0:
                for k in range(p):
                    G[i, k] += s * Pm[j, k]


@njit(cache=True)
def covariance_update(Pm, S, lam, weight, G, A, L, X):  # pragma: no cover
    """In place: Pm <- (Pm - Pm S^T (lam/weight I + S Pm S^T)^-1 S Pm) / lam, i.e.
    Pm^-1 <- lam Pm^-1 + weight S^T S (symmetrized). G = S Pm and A = its
    N x N system, L its factor, X = A^-1 G are left in the workspaces.
    Returns False (Pm untouched) if A is not positive definite."""
    n, p = S.shape
    matmul_into(S, Pm, G)
    for i in range(n):
        for l in range(i + 1):
            s = 0.0
            for k in range(p):
                s += G[i, k] * S[l, k]
            A[i, l] = s
            A[l, i] = s
        A[i, i] += lam / weight
    if cholesky(A, L) < 0.0:
        return False
    for k in range(p):
        # X[:, k] = A^-1 G[:, k], in place in X (column by column)
        for i in range(n):
            s = G[i, k]
            for m in range(i):
                s -= L[i, m] * X[m, k]
            X[i, k] = s / L[i, i]
        for i in range(n - 1, -1, -1):
            s = X[i, k]
            for m in range(i + 1, n):
                s -= L[m, i] * X[m, k]
            X[i, k] = s / L[i, i]
    inv = 1.0 / lam
    for j in range(p):
        for k in range(j, p):
            s = Pm[j, k]
            for i in range(n):
                s -= G[i, j] * X[i, k]
            s *= inv
            Pm[j, k] = s
            Pm[k, j] = s
    return True


@njit(cache=True)
def bound_trace(Pm, max_trace):  # pragma: no cover
    p = Pm.shape[0]
    tr = 0.0
    for j in range(p):
        tr += Pm[j, j]
    if tr > max_trace:
        f = max_trace / tr
        for j in range(p):
            for k in range(p):
                Pm[j, k] *= f
    return tr


@njit(cache=True)
def rls_step(
    state, h, S, y, forgetting, max_trace, G, A, L, X, r, u
):  # pragma: no cover
    n, p = S.shape
    if not (math.isfinite(h) and h > 0.0 and all_finite(S) and all_finite(y)):
        state[p] += 1.0
        return False
    lam = math.exp(-forgetting * h)
    Pm = state[p + 2 :].reshape((p, p))
    # Prediction error and the gain direction use the prior covariance:
    # Phi+ = Phi + P S^T (lam I + S P S^T)^-1 e = Phi + G^T A^-1 e.
    for i in range(n):
        s = y[i]
        for k in range(p):
            s -= S[i, k] * state[k]
        r[i] = s
    if not covariance_update(Pm, S, lam, 1.0, G, A, L, X):
        state[p] += 1.0
        return False
    cholesky_solve(L, r, u)
    for k in range(p):
        s = 0.0
        for i in range(n):
            s += G[i, k] * u[i]
        state[k] += s
    state[p + 1] = bound_trace(Pm, max_trace)
    return True


@njit(cache=True)
def composite_step(
    state, h, S, y, drive, use_drive, lam0, k0, G, A, L, X, r, u
):  # pragma: no cover
    n, p = S.shape
    if not (
        math.isfinite(h)
        and h > 0.0
        and all_finite(S)
        and all_finite(y)
        and all_finite(drive)
    ):
        state[p] += 1.0
        return False
    Pm = state[p + 2 :].reshape((p, p))
    tr = 0.0
    for j in range(p):
        tr += Pm[j, j]
    lam_t = lam0 * max(0.0, 1.0 - tr / k0)  # bounded-gain forgetting
    a = math.exp(-lam_t * h)
    # Gain: Gamma+^-1 = a Gamma^-1 + h W^T W.
    if not covariance_update(Pm, S, a, h, G, A, L, X):
        state[p] += 1.0
        return False
    # Prediction-error term, backward Euler with Gamma+:
    # Phi+ = Phi + h Gamma+ W^T (I + h W Gamma+ W^T)^-1 (y - W Phi).
    matmul_into(S, Pm, G)
    for i in range(n):
        for m in range(i + 1):
            s = 0.0
            for k in range(p):
                s += G[i, k] * S[m, k]
            A[i, m] = h * s
            A[m, i] = h * s
        A[i, i] += 1.0
        s = y[i]
        for k in range(p):
            s -= S[i, k] * state[k]
        r[i] = s
    if cholesky(A, L) < 0.0:  # cannot happen for PD Gamma+; kept as a guard
        state[p] += 1.0
        return False
    cholesky_solve(L, r, u)
    for k in range(p):
        s = 0.0
        for i in range(n):
            s += G[i, k] * u[i]
        state[k] += h * s
    if use_drive:
        for j in range(p):
            s = 0.0
            for k in range(p):
                s += Pm[j, k] * drive[k]
            state[j] -= h * s
    state[p + 1] = lam_t
    return True


@njit(cache=True)
def drem_step(state, h, S, y, rate, gain, rcond_min, L, x):  # pragma: no cover
    n, p = S.shape
    if not (math.isfinite(h) and h > 0.0 and all_finite(S) and all_finite(y)):
        state[p] += 1.0
        return False
    a = math.exp(-rate * h)
    off = p + 2
    Phi = state[off : off + p * p].reshape((p, p))
    Yv = state[off + p * p : off + p * p + p]
    accumulate_information(Phi, Yv, S, y, a, h)
    if cholesky(Phi, L) < rcond_min:  # singular so far: Delta = 0, hold
        state[p + 1] = 0.0
        return True
    # log Delta_bar = (log det Phi - sum log Phi_jj) / P, <= 0 (Hadamard).
    logd = 0.0
    for j in range(p):
        logd += 2.0 * math.log(L[j, j]) - math.log(Phi[j, j])
    delta = math.exp(logd / p)
    cholesky_solve(L, Yv, x)  # x = Phi^-1 Y = adj(Phi) Y / det(Phi)
    if not all_finite(x):
        state[p] += 1.0
        return False
    e = math.exp(-gain * delta * delta * h)
    for k in range(p):
        state[k] = x[k] + (state[k] - x[k]) * e
    state[p + 1] = delta
    return True


@njit(cache=True)
def stack_information(stack_S, filled, Om):  # pragma: no cover
    p = Om.shape[0]
    n = stack_S.shape[1]
    Om[:, :] = 0.0
    for m in range(filled):
        for j in range(p):
            for k in range(j + 1):
                s = 0.0
                for i in range(n):
                    s += stack_S[m, i, j] * stack_S[m, i, k]
                Om[j, k] += s
    for j in range(p):
        for k in range(j):
            Om[k, j] = Om[j, k]


@njit(cache=True)
def concurrent_step(
    state, h, S, y, size, gain, mu, interval, novelty, A, L, b, Om_try, v, w
):  # pragma: no cover
    n, p = S.shape
    if not (math.isfinite(h) and h > 0.0 and all_finite(S) and all_finite(y)):
        state[p] += 1.0
        return False
    o = p + 2
    filled = int(state[o])
    o += 2  # [filled, time since the last recording]
    Om = state[o : o + p * p].reshape((p, p))
    o += p * p
    Xi = state[o : o + p]
    o += p
    last = state[o : o + n * p].reshape((n, p))
    o += n * p
    stack_S = state[o : o + size * n * p].reshape((size, n, p))
    o += size * n * p
    stack_y = state[o : o + size * n].reshape((size, n))
    o_v = o + size * n  # the warm start of the eigenvector of lambda_min(Omega)

    energy = 0.0
    for i in range(n):
        for k in range(p):
            energy += S[i, k] * S[i, k]

    # -- recording: singular-value-maximizing selection (Chowdhary and Johnson 2011)
    since = state[p + 3] + h
    if since >= interval and energy > 0.0:
        diff = 0.0
        for i in range(n):
            for k in range(p):
                d = S[i, k] - last[i, k]
                diff += d * d
        if diff >= novelty * energy:
            slot = -1
            best = state[p + 1]
            if filled < size:
                slot = filled
                filled += 1
            else:
                for m in range(size):
                    for j in range(p):
                        for k in range(j + 1):
                            s = Om[j, k]
                            for i in range(n):
                                s += S[i, j] * S[i, k] - (
                                    stack_S[m, i, j] * stack_S[m, i, k]
                                )
                            Om_try[j, k] = s
                            Om_try[k, j] = s
                    v[:] = state[o_v : o_v + p]
                    lam = min_eigenvalue(Om_try, L, v, w)
                    if lam > best:
                        best = lam
                        slot = m
            if slot >= 0:
                for i in range(n):
                    stack_y[slot, i] = y[i]
                    for k in range(p):
                        stack_S[slot, i, k] = S[i, k]
                stack_information(stack_S, filled, Om)
                for k in range(p):
                    s = 0.0
                    for m in range(filled):
                        for i in range(n):
                            s += stack_S[m, i, k] * stack_y[m, i]
                    Xi[k] = s
                v[:] = state[o_v : o_v + p]
                state[p + 1] = min_eigenvalue(Om, L, v, w)
                state[o_v : o_v + p] = v
                state[p + 2] = filled
            for i in range(n):
                for k in range(p):
                    last[i, k] = S[i, k]
            since = 0.0
    state[p + 3] = since

    # -- update, backward Euler:
    # (I + c (w S^T S + Om)) Phi+ = Phi + c (w S^T y + Xi),  c = h gamma, w = 1/m^2
    c = h * gain
    w = 1.0 / (1.0 + mu * energy)
    for j in range(p):
        for k in range(j + 1):
            s = 0.0
            for i in range(n):
                s += S[i, j] * S[i, k]
            v = c * (w * s + Om[j, k])
            A[j, k] = v
            A[k, j] = v
        A[j, j] += 1.0
        s = 0.0
        for i in range(n):
            s += S[i, j] * y[i]
        b[j] = state[j] + c * (w * s + Xi[j])
    if cholesky(A, L) < 0.0:
        state[p] += 1.0
        return False
    cholesky_solve(L, b, b)
    for k in range(p):
        state[k] = b[k]
    return True
