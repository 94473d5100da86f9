"""The joint-space mass matrix M(q; phi) from a Newton-Euler pass, without Drake.

Layer: numerics. Imports numba and drakeft.kernels only.
"""

from __future__ import annotations

import numba

from drakeft.kernels.slotine_li import C_S

__all__ = ["mass_matrix_kernel"]


@numba.njit(cache=True)
def mass_matrix_kernel(C, W, phi, d, out):  # pragma: no cover
    """M(q; phi) (N x N) into ``out`` from a Newton-Euler pass's transforms.

    W must hold the joint transforms of the pass at q (any slotine_li_kernel call
    at that q writes them); C, W are InertialRegressor.kernel_arguments()[:2],
    phi the 10 N standard parameters (inertia about each body origin, in the
    body frame; see drakeft.dynamics), d an (N, 6) workspace. With
    d_i^(j) = X_j<-i s_i, the motion subspace of joint i in body j's frame,

        M_ik = sum_{j >= max(i, k)} d_i^(j)T I_j d_k^(j),
        I_j (w, u) = (I_o w + h x u, m u - h x w),  h = m c,

    which is the acceleration part of the regressor: M(q; phi) qddot =
    S(q, 0, qddot) phi - S(q, 0, 0) phi, linear in phi. Allocates nothing.
    """
    n = out.shape[0]
    for i in range(n):
        for k in range(n):
            out[i, k] = 0.0
    for j in range(n):
        E = W[j, 0:9]
        r = W[j, 9:12]
        for i in range(j):  # carry d_i from body j-1 to body j
            w0, w1, w2 = d[i, 0], d[i, 1], d[i, 2]
            t0 = d[i, 3] - (r[1] * w2 - r[2] * w1)
            t1 = d[i, 4] - (r[2] * w0 - r[0] * w2)
            t2 = d[i, 5] - (r[0] * w1 - r[1] * w0)
            for a in range(3):
                e0, e1, e2 = E[3 * a], E[3 * a + 1], E[3 * a + 2]
                d[i, a] = e0 * w0 + e1 * w1 + e2 * w2
                d[i, 3 + a] = e0 * t0 + e1 * t1 + e2 * t2
        for a in range(6):
            d[j, a] = C[j, C_S + a]  # s_j, the motion subspace in body coordinates
        b = 10 * j
        m = phi[b]
        h0, h1, h2 = phi[b + 1], phi[b + 2], phi[b + 3]
        ixx, ixy, ixz = phi[b + 4], phi[b + 5], phi[b + 6]
        iyy, iyz, izz = phi[b + 7], phi[b + 8], phi[b + 9]
        for k in range(j + 1):
            w0, w1, w2 = d[k, 0], d[k, 1], d[k, 2]
            u0, u1, u2 = d[k, 3], d[k, 4], d[k, 5]
            # f = I_j d_k
            n0 = ixx * w0 + ixy * w1 + ixz * w2 + (h1 * u2 - h2 * u1)
            n1 = ixy * w0 + iyy * w1 + iyz * w2 + (h2 * u0 - h0 * u2)
            n2 = ixz * w0 + iyz * w1 + izz * w2 + (h0 * u1 - h1 * u0)
            f0 = m * u0 - (h1 * w2 - h2 * w1)
            f1 = m * u1 - (h2 * w0 - h0 * w2)
            f2 = m * u2 - (h0 * w1 - h1 * w0)
            for i in range(k + 1):
                out[i, k] += (
                    d[i, 0] * n0
                    + d[i, 1] * n1
                    + d[i, 2] * n2
                    + d[i, 3] * f0
                    + d[i, 4] * f1
                    + d[i, 5] * f2
                )
    for i in range(n):
        for k in range(i):
            out[i, k] = out[k, i]
