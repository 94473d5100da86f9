"""The Newton-Euler Slotine-Li regressor kernel (eqs. 4-6), without Drake.

Layer: numerics. Imports numpy, numba and math only, so drakeft.online can call
it with pydrake absent. drakeft.dynamics.InertialRegressor packs the chain into
the constant array C this kernel reads (see the C_* offsets) and re-exports
everything here under its old names; the conventions (link parameters, frames,
the polarized recursion) are those of the drakeft.dynamics module docstring.

``slotine_li_kernel(q, v, v_r, vdot_r, C, S, W, YW)`` writes S_r (N x 10N) into
S and returns 0, or k + 1 if argument k is not finite.
"""

from __future__ import annotations

import numpy as np
from numba import njit

REVOLUTE = 0
PRISMATIC = 1


# --------------------------------------------------------------------------------
# numba kernels
#
# Everything the recursion needs about joint i is packed in row i of one constant
# array C (see C_* offsets), gravity in row N; scratch space is an array W of
# N + 1 rows. Few arguments keep numba's per-call dispatch cost low, and the
# kernel allocates nothing.
# --------------------------------------------------------------------------------

# row i of C: joint type, axis in F (= in M), X_PF, X_MB, motion subspace s_i in B
C_TYPE = 0
C_AXIS = 1  # 3
C_RPF = 4  # 9, row-major
C_PPF = 13  # 3
C_RMB = 16  # 9, row-major
C_PMB = 25  # 3
C_S = 28  # 6: (angular, linear) in body coordinates
C_WIDTH = 34
# row N of C: the world's spatial acceleration (0, -g) in world coordinates
# row i of W: E_i = R_BP (9, row-major), r_i = p_PB_P (3); the link regressors
# Y_i (6 x 10) go in a separate (N, 6, 10) array YW.
W_E = 0
W_R = 9
# row N of W: vectors
W_V = 0
W_VR = 6
W_AR = 12
W_TMP = 18
W_D = 24
W_RFM = 30
W_RPM = 39
W_WIDTH = 48

OK = 0


@njit(cache=True, inline="always")
def add_cross(Y, col, row0, scale, a0, a1, a2, b0, b1, b2):
    """Y[row0:row0+3, col] += scale * (a x b)."""
    Y[row0, col] += scale * (a1 * b2 - a2 * b1)
    Y[row0 + 1, col] += scale * (a2 * b0 - a0 * b2)
    Y[row0 + 2, col] += scale * (a0 * b1 - a1 * b0)


@njit(cache=True, inline="always")
def fill_link_regressor(Y, w, u, wr, ur, al, a):
    """Y (6 x 10) with Y [m, h, I_o] = I A_r + (V_r x* I V + V x* I V_r) / 2.

    (w, u) = V, (wr, ur) = V_r, (al, a) = A_r, all in body coordinates; rows 0-2
    are the moment about Bo, rows 3-5 the force. With [x][y] = y x^T - (x.y) 1:
      m:   N = 0,  F = a + (wr x u + w x ur) / 2
      h:   N = -[a] + (wr u^T - u wr^T + w ur^T - ur w^T) / 2
           F = [al] + (w wr^T + wr w^T) / 2 - (w.wr) 1
      I_o: N = L(al) + ([wr] L(w) + [w] L(wr)) / 2,  I_o x = L(x) [xx xy xz yy yz zz]
    """
    for r in range(6):
        for c in range(10):
            Y[r, c] = 0.0
    # m
    Y[3, 0] = a[0]
    Y[4, 0] = a[1]
    Y[5, 0] = a[2]
    add_cross(Y, 0, 3, 0.5, wr[0], wr[1], wr[2], u[0], u[1], u[2])
    add_cross(Y, 0, 3, 0.5, w[0], w[1], w[2], ur[0], ur[1], ur[2])
    # h
    wwr = w[0] * wr[0] + w[1] * wr[1] + w[2] * wr[2]
    for r in range(3):
        for c in range(3):
            Y[r, 1 + c] = 0.5 * (
                wr[r] * u[c] - u[r] * wr[c] + w[r] * ur[c] - ur[r] * w[c]
            )
            Y[3 + r, 1 + c] = 0.5 * (w[r] * wr[c] + wr[r] * w[c])
        Y[3 + r, 1 + r] -= wwr
    Y[0, 2] += a[2]
    Y[0, 3] -= a[1]
    Y[1, 1] -= a[2]
    Y[1, 3] += a[0]
    Y[2, 1] += a[1]
    Y[2, 2] -= a[0]
    Y[3, 2] -= al[2]
    Y[3, 3] += al[1]
    Y[4, 1] += al[2]
    Y[4, 3] -= al[0]
    Y[5, 1] -= al[1]
    Y[5, 2] += al[0]
    # I_o. Columns of L(x): xx (x0,0,0), xy (x1,x0,0), xz (x2,0,x0), yy (0,x1,0),
    # yz (0,x2,x1), zz (0,0,x2).
    Y[0, 4] = al[0]
    Y[0, 5] = al[1]
    Y[1, 5] = al[0]
    Y[0, 6] = al[2]
    Y[2, 6] = al[0]
    Y[1, 7] = al[1]
    Y[1, 8] = al[2]
    Y[2, 8] = al[1]
    Y[2, 9] = al[2]
    add_cross(Y, 4, 0, 0.5, wr[0], wr[1], wr[2], w[0], 0.0, 0.0)
    add_cross(Y, 4, 0, 0.5, w[0], w[1], w[2], wr[0], 0.0, 0.0)
    add_cross(Y, 5, 0, 0.5, wr[0], wr[1], wr[2], w[1], w[0], 0.0)
    add_cross(Y, 5, 0, 0.5, w[0], w[1], w[2], wr[1], wr[0], 0.0)
    add_cross(Y, 6, 0, 0.5, wr[0], wr[1], wr[2], w[2], 0.0, w[0])
    add_cross(Y, 6, 0, 0.5, w[0], w[1], w[2], wr[2], 0.0, wr[0])
    add_cross(Y, 7, 0, 0.5, wr[0], wr[1], wr[2], 0.0, w[1], 0.0)
    add_cross(Y, 7, 0, 0.5, w[0], w[1], w[2], 0.0, wr[1], 0.0)
    add_cross(Y, 8, 0, 0.5, wr[0], wr[1], wr[2], 0.0, w[2], w[1])
    add_cross(Y, 8, 0, 0.5, w[0], w[1], w[2], 0.0, wr[2], wr[1])
    add_cross(Y, 9, 0, 0.5, wr[0], wr[1], wr[2], 0.0, 0.0, w[2])
    add_cross(Y, 9, 0, 0.5, w[0], w[1], w[2], 0.0, 0.0, wr[2])


@njit(cache=True, inline="always")
def motion_transform(E, r, x, out):
    """out = X x for X = [E 0; -E [r] E]: (E w, E (u - r x w)); E row-major (9)."""
    w0, w1, w2 = x[0], x[1], x[2]
    t0 = x[3] - (r[1] * w2 - r[2] * w1)
    t1 = x[4] - (r[2] * w0 - r[0] * w2)
    t2 = x[5] - (r[0] * w1 - r[1] * w0)
    for k in range(3):
        e0, e1, e2 = E[3 * k], E[3 * k + 1], E[3 * k + 2]
        out[k] = e0 * w0 + e1 * w1 + e2 * w2
        out[3 + k] = e0 * t0 + e1 * t1 + e2 * t2


@njit(cache=True, inline="always")
def all_finite(x):
    for k in range(x.shape[0]):
        if not np.isfinite(x[k]):
            return False
    return True


@njit(cache=True)
def ne_core(q, v, vr, vdr, C, S, W, YW):
    """Slotine-Li regressor S (N x 10N); the identification one when vr = v.

    Per joint i: X_PB(q_i) = X_PF X_FM(q_i) X_MB, P the previous moving body or the
    world. Returns 0, or k + 1 if argument k (q, v, vr, vdr) is not finite (then S
    is not meaningful).
    """
    n = q.shape[0]
    if not all_finite(q):
        return 1
    if not all_finite(v):
        return 2
    if not all_finite(vr):
        return 3
    if not all_finite(vdr):
        return 4
    vec = W[n]
    V = vec[W_V : W_V + 6]
    Vr = vec[W_VR : W_VR + 6]
    Ar = vec[W_AR : W_AR + 6]
    tmp = vec[W_TMP : W_TMP + 6]
    d = vec[W_D : W_D + 6]
    R_FM = vec[W_RFM : W_RFM + 9]
    R_PM = vec[W_RPM : W_RPM + 9]
    for k in range(6):
        V[k] = 0.0
        Vr[k] = 0.0
        Ar[k] = C[n, k]
    for i in range(n):
        c = C[i]
        w = W[i]
        x, y, z = c[C_AXIS], c[C_AXIS + 1], c[C_AXIS + 2]
        # X_FM(q)
        if c[C_TYPE] == 0.0:  # revolute, Rodrigues
            cq = np.cos(q[i])
            sq = np.sin(q[i])
            t = 1.0 - cq
            R_FM[0] = cq + x * x * t
            R_FM[1] = x * y * t - z * sq
            R_FM[2] = x * z * t + y * sq
            R_FM[3] = y * x * t + z * sq
            R_FM[4] = cq + y * y * t
            R_FM[5] = y * z * t - x * sq
            R_FM[6] = z * x * t - y * sq
            R_FM[7] = z * y * t + x * sq
            R_FM[8] = cq + z * z * t
            p0 = 0.0
            p1 = 0.0
            p2 = 0.0
        else:  # prismatic
            for k in range(9):
                R_FM[k] = 0.0
            R_FM[0] = 1.0
            R_FM[4] = 1.0
            R_FM[8] = 1.0
            p0 = x * q[i]
            p1 = y * q[i]
            p2 = z * q[i]
        # R_PM = R_PF R_FM
        for a_ in range(3):
            f0 = c[C_RPF + 3 * a_]
            f1 = c[C_RPF + 3 * a_ + 1]
            f2 = c[C_RPF + 3 * a_ + 2]
            for b_ in range(3):
                R_PM[3 * a_ + b_] = (
                    f0 * R_FM[b_] + f1 * R_FM[3 + b_] + f2 * R_FM[6 + b_]
                )
        # E = R_BP = (R_PM R_MB)^T, r = p_PB = p_PF + R_PF p_FM + R_PM p_MB
        pm0, pm1, pm2 = c[C_PMB], c[C_PMB + 1], c[C_PMB + 2]
        for a_ in range(3):
            m0 = R_PM[3 * a_]
            m1 = R_PM[3 * a_ + 1]
            m2 = R_PM[3 * a_ + 2]
            for b_ in range(3):
                w[W_E + 3 * b_ + a_] = (
                    m0 * c[C_RMB + b_] + m1 * c[C_RMB + 3 + b_] + m2 * c[C_RMB + 6 + b_]
                )
            w[W_R + a_] = (
                c[C_PPF + a_]
                + c[C_RPF + 3 * a_] * p0
                + c[C_RPF + 3 * a_ + 1] * p1
                + c[C_RPF + 3 * a_ + 2] * p2
                + m0 * pm0
                + m1 * pm1
                + m2 * pm2
            )
        E = w[W_E : W_E + 9]
        r = w[W_R : W_R + 3]
        s = c[C_S : C_S + 6]
        # velocities, and A_r = X A_r + s vdot_r + (V_r x s v_i + V x s v_r,i) / 2
        motion_transform(E, r, V, tmp)
        for k in range(6):
            V[k] = tmp[k] + s[k] * v[i]
        motion_transform(E, r, Vr, tmp)
        for k in range(6):
            Vr[k] = tmp[k] + s[k] * vr[i]
        motion_transform(E, r, Ar, tmp)
        for k in range(6):
            Ar[k] = tmp[k] + s[k] * vdr[i]
        # motion cross product (w, u) x (sw, su) = (w x sw, w x su + u x sw)
        hv = 0.5 * v[i]
        hr = 0.5 * vr[i]
        for k in range(3):
            k1 = (k + 1) % 3
            k2 = (k + 2) % 3
            Ar[k] += hv * (Vr[k1] * s[k2] - Vr[k2] * s[k1]) + hr * (
                V[k1] * s[k2] - V[k2] * s[k1]
            )
            Ar[3 + k] += hv * (
                Vr[k1] * s[3 + k2]
                - Vr[k2] * s[3 + k1]
                + Vr[3 + k1] * s[k2]
                - Vr[3 + k2] * s[k1]
            ) + hr * (
                V[k1] * s[3 + k2]
                - V[k2] * s[3 + k1]
                + V[3 + k1] * s[k2]
                - V[3 + k2] * s[k1]
            )
        fill_link_regressor(
            YW[i],
            V[0:3],
            V[3:6],
            Vr[0:3],
            Vr[3:6],
            Ar[0:3],
            Ar[3:6],
        )
    # S[i, block j] = (X_j<-i s_i)^T Y_j for j >= i, zero for j < i.
    for i in range(n):
        for col in range(10 * i):
            S[i, col] = 0.0
        for k in range(6):
            d[k] = C[i, C_S + k]
        for j in range(i, n):
            if j > i:
                motion_transform(W[j, W_E : W_E + 9], W[j, W_R : W_R + 3], d, tmp)
                for k in range(6):
                    d[k] = tmp[k]
            # Y_j is zero in rows 0-2 of column 0 and rows 3-5 of columns 4-9.
            Y = YW[j]
            d0, d1, d2, d3, d4, d5 = d[0], d[1], d[2], d[3], d[4], d[5]
            b = 10 * j
            S[i, b] = d3 * Y[3, 0] + d4 * Y[4, 0] + d5 * Y[5, 0]
            for col in range(1, 4):
                S[i, b + col] = (
                    d0 * Y[0, col]
                    + d1 * Y[1, col]
                    + d2 * Y[2, col]
                    + d3 * Y[3, col]
                    + d4 * Y[4, col]
                    + d5 * Y[5, col]
                )
            for col in range(4, 10):
                S[i, b + col] = d0 * Y[0, col] + d1 * Y[1, col] + d2 * Y[2, col]
    return OK


#: The compiled Slotine-Li / identification regressor, for numba callers (see
#: InertialRegressor.kernel_arguments).
slotine_li_kernel = ne_core


@njit(cache=True)
def ne_batch(Q, V, VR, VDR, C, S, W, YW):
    """ne_core over the rows of Q, V, VR, VDR; returns (code, sample index)."""
    for k in range(Q.shape[0]):
        code = ne_core(Q[k], V[k], VR[k], VDR[k], C, S[k], W, YW)
        if code != OK:
            return code, k
    return OK, -1
