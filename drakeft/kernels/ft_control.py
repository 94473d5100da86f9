"""The adaptive finite-time controller's whole step (eqs. 25, 27, 29) as one kernel.

Layer: numerics. Imports numba, math and drakeft.kernels only. The law, its two
discretizations and the layout of its arguments are documented in
drakeft.online.controllers.adaptive_ft, the plain class that calls
``ft_control_step``.
"""

from __future__ import annotations

import math

import numba

from drakeft.kernels.controllers import (
    leakage_step_kernel,
    robust_scale,
    sliding_errors,
    torque_kernel,
)
from drakeft.kernels.linalg import cholesky, cholesky_solve
from drakeft.kernels.mass_matrix import mass_matrix_kernel
from drakeft.kernels.slotine_li import slotine_li_kernel

__all__ = [
    "G_EPS",
    "G_FLOOR",
    "G_GAMMA",
    "G_IMPLICIT",
    "G_LAMBDA",
    "G_NOMINAL",
    "G_ROBUST",
    "G_SRA",
    "NUM_SCALARS",
    "ft_control_step",
    "predicted_errors",
]

# Layout of the constant gain vector (N = joints): K1 at [0, N), K2 at [N, 2N),
# then the scalars below at 2N + offset, then the nominal parameters (if any).
G_LAMBDA, G_GAMMA, G_EPS, G_ROBUST, G_IMPLICIT, G_SRA, G_FLOOR, G_NOMINAL = range(8)
NUM_SCALARS = 8


@numba.njit(cache=True)
def predicted_errors(
    K1,
    K2,
    scale,
    c,
    h,
    floor,
    S,
    cols,
    phi_model,
    C,
    W,
    phi_std,
    d,
    Mh,
    A,
    e_s,
    e_D,
    e_G,
):  # pragma: no cover
    """The two predictions of the sample-rate-aware step (module docstring):

        e_D = (M_hat + h D)^-1 M_hat e_s,  e_G = (M_hat + h c S_r S_r^T)^-1 M_hat e_D,

    M_hat = M(q; phi_model) + floor h diag(K1), or the floor alone if that is not
    positive definite; D = diag(K1 + K2 scale). Mh, A are (N, N) workspaces.
    Returns 1 if the floor alone was used, else 0."""  # fmt: skip
    n = S.shape[0]
    p = cols.shape[0]
    for k in range(phi_std.shape[0]):
        phi_std[k] = 0.0
    for j in range(p):
        phi_std[cols[j]] = phi_model[j]
    mass_matrix_kernel(C, W, phi_std, d, Mh)
    for i in range(n):
        Mh[i, i] += floor * h * K1[i]
    for i in range(n):
        for k in range(n):
            A[i, k] = Mh[i, k]
    used_floor = 0
    if cholesky(A, A) < 0.0:  # in place: A holds its factor L
        used_floor = 1
        for i in range(n):
            for k in range(n):
                Mh[i, k] = 0.0
            Mh[i, i] = floor * h * K1[i]
    # damping: (M_hat + h D) e_D = M_hat e_s
    for i in range(n):
        s = 0.0
        for k in range(n):
            s += Mh[i, k] * e_s[k]
        e_D[i] = s
        for k in range(n):
            A[i, k] = Mh[i, k]
        A[i, i] += h * (K1[i] + K2[i] * scale)
    cholesky(A, A)  # SPD: M_hat SPD, D >= 0
    cholesky_solve(A, e_D, e_D)
    # gradient: (M_hat + h c S S^T) e_G = M_hat e_D
    hc = h * c
    for i in range(n):
        s = 0.0
        for k in range(n):
            s += Mh[i, k] * e_D[k]
        e_G[i] = s
        for k in range(i + 1):
            s = 0.0
            for j in range(p):
                s += S[i, cols[j]] * S[k, cols[j]]
            A[i, k] = Mh[i, k] + hc * s
            A[k, i] = A[i, k]
    cholesky(A, A)  # SPD: M_hat SPD, S S^T PSD
    cholesky_solve(A, e_G, e_G)
    return used_floor


@numba.njit(cache=True)
def ft_control_step(
    x, xd, qdd_d, qb, gains, h, cols, sign, C, W, YW, S, work, mats, d, phi, tau
):  # pragma: no cover
    """One control step in place: on entry phi is Phi_hat_k, on exit phi is
    Phi_hat_k+1 and tau is tau_k (both schemes: drakeft.online.controllers.adaptive_ft).

    x = [q; qdot], xd = [q_d; qdot_d], qb = Q B_c (the parameter target); gains
    holds K1, K2 and the scalars G_*; h is the step (s); C, W, YW are
    InertialRegressor.kernel_arguments(); S (N, 10N), work (9N + P + 10N),
    mats (2, N, N) and d (N, 6) are workspaces. Returns 0; or the index + 1 of
    the first non-finite argument among (q, qdot, qdot_r, qddot_r) from
    slotine_li_kernel, or 5 for a non-finite qb (then nothing is written);
    -1 when the sample-rate-aware step fell back to the floor inertia.
    """
    n = tau.shape[0]
    p = phi.shape[0]
    q, v = x[:n], x[n:]
    K1, K2 = gains[:n], gains[n : 2 * n]
    g = gains[2 * n :]
    v_r = work[:n]
    vdot_r = work[n : 2 * n]
    e_s = work[2 * n : 3 * n]
    e_p = work[3 * n : 4 * n]
    phi_next = work[4 * n : 4 * n + p]
    for j in range(p):
        if not math.isfinite(qb[j]):
            return 5
    sliding_errors(q, v, xd[:n], xd[n:], qdd_d, g[G_LAMBDA], v_r, vdot_r, e_s)
    if g[G_SRA] > 0.0:
        # S_r and M_hat at the middle of the hold interval [t_k, t_k + h]
        # (first-order prediction along the reference acceleration qddot_r).
        base = 4 * n + p + 10 * n
        q_m = work[base : base + n]
        v_m = work[base + n : base + 2 * n]
        v_rm = work[base + 2 * n : base + 3 * n]
        hh = 0.5 * h
        for i in range(n):
            q_m[i] = q[i] + hh * v[i]
            v_m[i] = v[i] + hh * vdot_r[i]
            v_rm[i] = v_r[i] + hh * vdot_r[i]
        code = slotine_li_kernel(q_m, v_m, v_rm, vdot_r, C, S, W, YW)
    else:
        code = slotine_li_kernel(q, v, v_r, vdot_r, C, S, W, YW)
    if code != 0:
        return code
    c = h * g[G_GAMMA]
    robust = int(g[G_ROBUST])
    scale = robust_scale(e_s, robust, g[G_EPS])
    status = 0
    if g[G_SRA] > 0.0:
        phi_model = gains[2 * n + NUM_SCALARS :] if g[G_NOMINAL] > 0.0 else qb
        phi_std = work[4 * n + p : 4 * n + p + 10 * n]
        e_G = work[8 * n + p + 10 * n : 9 * n + p + 10 * n]
        used_floor = predicted_errors(
            K1, K2, scale, c, h, g[G_FLOOR], S, cols, phi_model, C, W, phi_std,
            d, mats[0], mats[1], e_s, e_p, e_G,
        )  # fmt: skip
        status = -used_floor
        e_damp, e_grad = e_p, e_G
    else:
        e_damp, e_grad = e_s, e_s
    leakage_step_kernel(
        phi, S, cols, e_grad, qb, c, g[G_IMPLICIT] > 0.0, sign, phi_next
    )  # (29)
    for j in range(p):
        phi[j] = phi_next[j]
    torque_kernel(K1, e_damp, scale, S, cols, phi, K2, tau)  # (27)
    return status
