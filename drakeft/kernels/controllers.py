"""The compiled pieces of the joint controllers' laws (eqs. 25, 27, 29), without Drake.

Layer: numerics. Imports numpy, numba and math only. The laws that call these
are the plain classes of drakeft.online.controllers; every kernel writes into
caller-provided arrays and allocates nothing.
"""

from __future__ import annotations

import math

import numba

__all__ = [
    "ROBUST_CODE",
    "leakage_step_kernel",
    "robust_scale",
    "robust_torque",
    "sliding_errors",
    "torque_kernel",
]

#: Codes of the robust terms of (27) in the kernels (see robust_scale).
ROBUST_CODE = {"none": 0, "sign": 1, "boundary_layer": 2}


@numba.njit(cache=True)
def sliding_errors(q, v, q_d, v_d, qdd_d, lam, v_r, vdot_r, e_s):  # pragma: no cover
    """(25), in place: v_r = qdot_r, vdot_r = qddot_r, e_s = qdot - qdot_r."""
    for i in range(q.shape[0]):
        e_q = q[i] - q_d[i]
        v_r[i] = v_d[i] - lam * e_q
        vdot_r[i] = qdd_d[i] - lam * (v[i] - v_d[i])
        e_s[i] = v[i] - v_r[i]


@numba.njit(cache=True)
def leakage_step_kernel(
    phi, S, cols, e_s, qb, c, implicit, sign, out
):  # pragma: no cover
    """Numba port of drakeft.laws.leakage_step_{implicit,explicit}, with the drive
    S_r^T e_s formed in place from the columns ``cols`` of S (c = h Gamma_d).
    Tests check it against drakeft.laws."""
    n = S.shape[0]
    p = cols.shape[0]
    norm2 = 0.0
    for j in range(p):
        d = 0.0
        for i in range(n):
            d += S[i, cols[j]] * e_s[i]
        if implicit:
            out[j] = phi[j] - c * d - qb[j]  # y - QB
            norm2 += out[j] * out[j]
        else:
            out[j] = phi[j] - c * d
            norm2 += (phi[j] - qb[j]) ** 2
    norm = math.sqrt(norm2)
    if implicit:
        # Phi_k+1 = QB + max(0, 1 - c/||y - QB||) (y - QB)  (sign +1)
        if sign > 0.0:
            scale = 1.0 - c / norm if norm > c else 0.0
        else:
            scale = 1.0 + c / norm if norm > 0.0 else 1.0
        for j in range(p):
            out[j] = qb[j] + scale * out[j]
    elif norm > 0.0:
        for j in range(p):
            out[j] -= sign * (c / norm) * (phi[j] - qb[j])


@numba.njit(cache=True)
def robust_scale(e, code, eps):  # pragma: no cover
    """1/rho of the robust term tau_r = -K2 e/rho by its code (ROBUST_CODE):
    0 ("none"), 1/||e|| ("sign"; 0 at e = 0), 1/max(||e||, eps) ("boundary_layer")."""
    norm = 0.0
    for i in range(e.shape[0]):
        norm += e[i] * e[i]
    norm = math.sqrt(norm)
    if code == 1:
        return 1.0 / norm if norm > 0.0 else 0.0
    if code == 2:
        return 1.0 / max(norm, eps)
    return 0.0


@numba.njit(cache=True)
def torque_kernel(K1, e, scale, S, cols, phi, K2, out):  # pragma: no cover
    """out = -K1 e + S[:, cols] phi - K2 e scale: (27) with the robust term
    -K2 e/rho written as a damping of gain K2 scale (scale = 1/rho)."""
    n = S.shape[0]
    for i in range(n):
        s = 0.0
        for j in range(cols.shape[0]):
            s += S[i, cols[j]] * phi[j]
        out[i] = -K1[i] * e[i] + s - K2[i] * e[i] * scale


@numba.njit(cache=True)
def robust_torque(K1, e_s, S, phi, K2, code, eps, out):  # pragma: no cover
    """out = -K1 e_s + S phi + tau_r (robust term by code, see robust_term)."""
    n, p = S.shape
    scale = robust_scale(e_s, code, eps)
    for i in range(n):
        s = 0.0
        for j in range(p):
            s += S[i, j] * phi[j]
        out[i] = -K1[i] * e_s[i] + s - K2[i] * e_s[i] * scale
