"""numba kernels of the kinematic estimators (paper Section III-A, eqs. 9-12).

The moved kernels (``filter_step``, ``accumulate_dt``, ``estimator_update``,
``position_measurement``, ``accumulate_residual``, ``centered_update``,
``rls_update``) return new arrays. The ``*_into`` kernels call them and write the
results into the caller's arrays (a block's discrete state, a control loop's
buffers), so one call per step does all the work and nothing is boxed back to
Python but a flag: the numbers are the same, bit for bit.

Layer: kernels. Imports numpy, numba, math and drakeft.kernels only.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from drakeft.kernels.laws import (
    gradient_step_implicit_kernel,
    kinematic_step_implicit_kernel,
    matTvec,
    matvec,
    symmetric_eigh,
)

__all__ = [
    "LAW_FT_EXPLICIT",
    "LAW_FT_IMPLICIT",
    "LAW_GRADIENT",
    "accumulate_dt",
    "accumulate_residual",
    "centered_update",
    "centered_update_into",
    "estimator_update",
    "estimator_update_into",
    "filter_step",
    "filter_update_into",
    "position_measurement",
    "rls_update",
    "rls_update_into",
]

#: Laws of the estimator kernels: the implicit (chattering-free) and explicit
#: steps of the finite-time law (12), and the implicit gradient step.
LAW_FT_IMPLICIT = 0
LAW_FT_EXPLICIT = 1
LAW_GRADIENT = 2


@njit(cache=True)
def filter_step(internal, Wa, x, a, h, inv_l1, step):
    """One step of the kinematic filter (drakeft.systems.kinematic.KinematicFilter).

    internal = [u_last; u_f] with u = [vec(W_a); x]. If step, first
    u_f <- a u_f + (1 - a) u_last and u_last <- [Wa; x]; a non-finite sample
    returns ok = False and leaves everything unchanged. Returns
    (ok, internal, R_f (3h), xdot_f (3)) with R_f = (W - W_f)/l1 and
    xdot_f = ((x - x_f) - (x0 - x0_f))/l1.
    """
    nw = 3 * (h + 1)
    nu = nw + 3
    Rf = np.empty(3 * h)
    xf = np.empty(3)
    out = internal.copy()
    if step:
        for i in range(nw):
            if not math.isfinite(Wa[i]):
                return False, internal, Rf, xf
        for i in range(3):
            if not math.isfinite(x[i]):
                return False, internal, Rf, xf
        b = 1.0 - a
        for i in range(nu):
            # u_f + (1 - a)(u_last - u_f): exact when u_last = u_f (arm at
            # rest), so R_f is exactly 0 rather than rounding noise that the
            # normalized law would follow at full speed.
            out[nu + i] = internal[nu + i] + b * (internal[i] - internal[nu + i])
        for i in range(nw):
            out[i] = Wa[i]
        for i in range(3):
            out[nw + i] = x[i]
    for r in range(3):
        for j in range(h):
            k = r * (h + 1) + j
            Rf[r * h + j] = (out[k] - out[nu + k]) * inv_l1
        k0 = r * (h + 1) + h
        xf[r] = ((out[nw + r] - out[nu + nw + r]) - (out[k0] - out[nu + k0])) * inv_l1
    return True, out, Rf, xf


@njit(cache=True)
def accumulate_dt(D, T, Rf, y, decay, weight):
    """D <- decay D + weight Rf^T Rf, T <- decay T + weight Rf^T y (eq. 10)."""
    m, h = Rf.shape
    D2 = np.empty((h, h))
    T2 = np.empty(h)
    for i in range(h):
        acc = 0.0
        for r in range(m):
            acc += Rf[r, i] * y[r]
        T2[i] = decay * T[i] + weight * acc
        for j in range(i, h):
            acc = 0.0
            for r in range(m):
                acc += Rf[r, i] * Rf[r, j]
            v = decay * D[i, j] + weight * acc
            D2[i, j] = v
            D2[j, i] = v
    return D2, T2


@njit(cache=True)
def estimator_update(theta, info, Rf_flat, y, decay, weight, c, law, sign):
    """One step of an estimator: eq. (10), then the law. Returns
    (ok, theta, info, lambda_min(D), ||T - D theta||).

    info = [vec(D) row-major; T]. ``sign`` = +1 is the converging law; -1
    reverses the step (used by tests to show the sign matters).
    """
    h = theta.shape[0]
    m = y.shape[0]
    for i in range(Rf_flat.shape[0]):
        if not math.isfinite(Rf_flat[i]):
            return False, theta, info, 0.0, 0.0
    for i in range(m):
        if not math.isfinite(y[i]):
            return False, theta, info, 0.0, 0.0
    Rf = Rf_flat.reshape((m, h))
    D = info[: h * h].reshape((h, h))
    T = info[h * h :]
    D2, T2 = accumulate_dt(D, T, Rf, y, decay, weight)
    lam, V = symmetric_eigh(D2)
    if law == LAW_FT_IMPLICIT:
        new = kinematic_step_implicit_kernel(theta, D2, T2, c, lam, V)
    elif law == LAW_FT_EXPLICIT:
        P = T2 - matvec(D2, theta)
        norm = math.sqrt(np.sum(P * P))
        if norm > 0.0:
            new = theta + (c / norm) * P
        else:
            new = theta.copy()
    else:
        new = gradient_step_implicit_kernel(theta, Rf, y, c)
    if sign != 1.0:
        new = theta + sign * (new - theta)
    P = T2 - matvec(D2, new)
    out = np.empty(h * h + h)
    out[: h * h] = D2.ravel()
    out[h * h :] = T2
    return True, new, out, lam[0], math.sqrt(np.sum(P * P))


@njit(cache=True)
def position_measurement(Wa, x, h):
    """(vec(W) (3h), y = x - x0 (3)) from W_a = [W, x0] (row-major 3 x (h+1))."""
    W = np.empty(3 * h)
    y = np.empty(3)
    for r in range(3):
        for j in range(h):
            W[r * h + j] = Wa[r * (h + 1) + j]
        y[r] = x[r] - Wa[r * (h + 1) + h]
    return W, y


@njit(cache=True)
def accumulate_residual(D, P, S, y, theta, decay, weight):
    """D <- decay D + w S^T S and P <- decay P + w S^T (y - S theta): eq. (10)
    for D and for P = T - D theta at the current estimate, without forming T."""
    m, h = S.shape
    r = y - matvec(S, theta)
    return accumulate_dt(D, P, S, r, decay, weight)


@njit(cache=True)
def centered_update(theta, info, S_flat, y, decay, weight, c, law, sign):
    """estimator_update with info = [vec(D); P] and P = T - D theta_hat.

    The laws are translation invariant, step(theta, D, T) = theta + step(0, D,
    T - D theta), so they are called at the origin with P. Returns
    (ok, theta, info, lambda_min(D), ||P||) with P after the step.
    """
    h = theta.shape[0]
    m = y.shape[0]
    for i in range(S_flat.shape[0]):
        if not math.isfinite(S_flat[i]):
            return False, theta, info, 0.0, 0.0
    for i in range(m):
        if not math.isfinite(y[i]):
            return False, theta, info, 0.0, 0.0
    S = S_flat.reshape((m, h))
    D = info[: h * h].reshape((h, h))
    P = info[h * h :]
    D2, P2 = accumulate_residual(D, P, S, y, theta, decay, weight)
    lam, V = symmetric_eigh(D2)
    zero = np.zeros(h)
    if law == LAW_FT_IMPLICIT:
        step = kinematic_step_implicit_kernel(zero, D2, P2, c, lam, V)
    else:
        norm = math.sqrt(np.sum(P2 * P2))
        step = (c / norm) * P2 if norm > 0.0 else zero
    step = sign * step
    P3 = P2 - matvec(D2, step)
    out = np.empty(h * h + h)
    out[: h * h] = D2.ravel()
    out[h * h :] = P3
    return True, theta + step, out, lam[0], math.sqrt(np.sum(P3 * P3))


@njit(cache=True)
def rls_update(theta, theta0, info, prior, lam_prev, S_flat, y, decay, weight, d_min):
    """One step of the kinematic RLS estimator, info = [vec(D); P = T - D theta_hat].
    Returns (ok, theta, info, prior, lambda_min(D), ||P||)."""
    h = theta.shape[0]
    m = y.shape[0]
    for i in range(S_flat.shape[0]):
        if not math.isfinite(S_flat[i]):
            return False, theta, info, prior, 0.0, 0.0
    for i in range(m):
        if not math.isfinite(y[i]):
            return False, theta, info, prior, 0.0, 0.0
    S = S_flat.reshape((m, h))
    D = info[: h * h].reshape((h, h))
    P = info[h * h :]
    # Covariance bounding: forget only while lambda_min(D + d I) stays >= d_min.
    full_min = max(lam_prev, 0.0) + prior
    rho = decay
    if rho * full_min < d_min:
        rho = min(1.0, d_min / full_min)
    D2, P2 = accumulate_residual(D, P, S, y, theta, rho, weight)
    d2 = rho * prior
    lam, V = symmetric_eigh(D2)
    # delta = (D + d I)^-1 (T + d theta0 - (D + d I) theta)
    b = P2 + d2 * (theta0 - theta)
    p = matTvec(V, b)
    coef = np.empty(h)
    for i in range(h):
        coef[i] = p[i] / (max(lam[i], 0.0) + d2)
    delta = matvec(V, coef)
    P3 = P2 - matvec(D2, delta)
    out = np.empty(h * h + h)
    out[: h * h] = D2.ravel()
    out[h * h :] = P3
    return True, theta + delta, out, d2, lam[0], math.sqrt(np.sum(P3 * P3))


@njit(cache=True)
def filter_update_into(internal, Wa, x, a, h, inv_l1, Rf, xf):
    """filter_step(..., step=True) written into ``internal``, ``Rf`` and ``xf``
    (left unchanged on a non-finite sample). Returns ok."""
    ok, out, Rf2, xf2 = filter_step(internal, Wa, x, a, h, inv_l1, True)
    if ok:
        internal[:] = out
        Rf[:] = Rf2
        xf[:] = xf2
    return ok


@njit(cache=True)
def estimator_update_into(
    theta, info, S_flat, y, decay, weight, c, law, sign, excitation, residual
):
    """estimator_update written into ``theta``, ``info``, ``excitation[0]`` and
    ``residual[0]`` (left unchanged on a non-finite sample). Returns ok."""
    ok, new, out, lam, res = estimator_update(
        theta, info, S_flat, y, decay, weight, c, law, sign
    )
    if ok:
        theta[:] = new
        info[:] = out
        excitation[0] = lam
        residual[0] = res
    return ok


@njit(cache=True)
def centered_update_into(
    theta,
    info,
    S_in,
    y_in,
    position,
    decay,
    weight,
    c,
    law,
    sign,
    excitation,
    residual,
):
    """centered_update written into the caller's arrays (as
    estimator_update_into). With ``position``, (S_in, y_in) are (W_a, x) and the
    measurement is position_measurement(W_a, x); else (S_in, y_in) = (S, y)."""
    h = theta.shape[0]
    if position:
        S, y = position_measurement(S_in, y_in, h)
    else:
        S = S_in
        y = y_in
    ok, new, out, lam, res = centered_update(
        theta, info, S, y, decay, weight, c, law, sign
    )
    if ok:
        theta[:] = new
        info[:] = out
        excitation[0] = lam
        residual[0] = res
    return ok


@njit(cache=True)
def rls_update_into(
    theta,
    theta0,
    info,
    prior,
    excitation,
    residual,
    S_in,
    y_in,
    position,
    decay,
    weight,
    d_min,
):
    """rls_update written into the caller's arrays: ``prior[0]`` is d_k, and
    ``excitation[0]`` holds lambda_min(D) of the previous step on entry (the
    covariance bound reads it) and of this step on return. Unchanged on a
    non-finite sample. Returns ok."""
    h = theta.shape[0]
    if position:
        S, y = position_measurement(S_in, y_in, h)
    else:
        S = S_in
        y = y_in
    ok, new, out, d2, lam, res = rls_update(
        theta, theta0, info, prior[0], excitation[0], S, y, decay, weight, d_min
    )
    if ok:
        theta[:] = new
        info[:] = out
        prior[0] = d2
        excitation[0] = lam
        residual[0] = res
    return ok
