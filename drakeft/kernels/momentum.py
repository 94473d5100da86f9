"""The momentum form of the dynamic regressor and its sampled filter.

Layer: kernels (numpy and numba only). drakeft.dynamics.DynamicRegressor and
drakeft.dynamics.MomentumFilter (see their docstrings for the scheme) call these.
"""

from __future__ import annotations

from numba import njit

from drakeft.kernels.joint_terms import joint_columns
from drakeft.kernels.slotine_li import C_WIDTH, OK, W_WIDTH, all_finite, ne_core

__all__ = [
    "COMPLEX_STEP",
    "MF_HEADER",
    "MF_REJECTED",
    "MF_SAMPLES",
    "momentum_core",
    "momentum_filter_packed",
    "momentum_filter_state",
    "momentum_filter_step",
]

#: Complex-step size of the momentum kernel (a power of two: the division is exact).
COMPLEX_STEP = 2.0**-66

# Layout of the MomentumFilter state: [samples, rejected, vec(S_f), tau_f, vec(E),
# vec(F)] (see momentum_filter_step).
MF_SAMPLES = 0  # 0 before the anchor, 1 after it, 2 later
MF_REJECTED = 1  # samples skipped (not finite)
MF_HEADER = 2  # where vec(S_f) (N x P row-major) starts


@njit(cache=True)
def momentum_core(q, v, Cn, Wc, YWc, Sc, qc, zc, vc, jm, Yp, Yc):
    """Y_p, Y_c (N x P) with Y_p Phi = (M + I_a) v and Y_c Phi = C^T v - g - f(v).

    One complex call of the identification kernel, with gravity negated (Cn:
    C with its gravity row negated), at q + i eps v, velocity i v and
    acceleration -i v / eps:

        ne_core = M(q + i eps v)(-i v/eps) + C(q + i eps v, i v) i v - g(q + i eps v)
                 = [Mdot v - C v - g] - i [M v / eps] + O(eps),

    since M(q + i eps v) = M + i eps Mdot + O(eps^2) and the velocity terms are
    quadratic in the velocity ((i v)(i v) = -v v). With Mdot = C + C^T (C the
    Christoffel factorization), the real part is C^T v - g and -eps times the
    imaginary part is M v, both exact to rounding (eps = 2^-66: no difference
    is taken, and scaling by powers of two is exact). Rigid-body dynamics has
    no velocity x acceleration products, so the huge imaginary acceleration
    reaches the real part only through the O(eps) imaginary part of the joint
    transforms: as Mdot v. One call replaces a real call (C v + g) and a
    complex one (M(q + i eps v) v), 30 % less time (measured on Baxter: Y_c
    equal to the two-call form to 9.5e-16 relative, Y_p to rounding).

    qc, zc, vc are complex (N,) scratch, Wc, YWc, Sc the complex
    scratch of the kernel. Returns 0, 1 (q not finite) or 2 (v not finite).
    """
    n = q.shape[0]
    if not all_finite(q):
        return 1
    if not all_finite(v):
        return 2
    eps = COMPLEX_STEP
    inv = 1.0 / eps
    for i in range(n):
        qc[i] = complex(q[i], eps * v[i])
        vc[i] = complex(0.0, v[i])
        zc[i] = complex(0.0, -v[i] * inv)
    ne_core(qc, vc, vc, zc, Cn, Sc, Wc, YWc)
    for i in range(n):
        for c in range(10 * n):
            Yc[i, c] = Sc[i, c].real
            Yp[i, c] = -eps * Sc[i, c].imag
    joint_columns(v, v, jm, Yc, -1.0, 0.0)
    joint_columns(v, v, jm, Yp, 0.0, 1.0)
    return OK


@njit(cache=True)
def momentum_filter_step(
    state, q, v, tau, consts, cols, Cn, Wc, YWc, Sc, qc, zc, vc, jm, Yp, Yc
):  # fmt: skip
    """MomentumFilter.step in place on state = [samples, rejected, vec(S_f), tau_f,
    vec(E), vec(F)]; consts = (a, (1 - a)/h, h). Returns 0, or 1/2 (q/v not
    finite), 3 (tau not finite): then the sample is skipped (see MomentumFilter)."""
    n = q.shape[0]
    p = cols.shape[0]
    a = consts[0]
    c = consts[1]
    h = consts[2]
    o_s = MF_HEADER
    o_t = MF_HEADER + n * p
    o_e = o_t + n
    o_f = o_e + n * p
    code = momentum_core(q, v, Cn, Wc, YWc, Sc, qc, zc, vc, jm, Yp, Yc)
    if code == OK and not all_finite(tau):
        code = 3
    if code != OK:
        state[1] += 1.0
        for k in range(o_s, o_e):
            state[k] *= a  # both sides skip the interval: S_f Phi - tau_f keeps
        state[0] = 0.0  # re-anchor at the next good sample
        return code
    if state[0] == 0.0:  # anchor: E for a trapezoidal first interval
        for i in range(n):
            for j in range(p):
                k = i * p + j
                yc = Yc[i, cols[j]]
                state[o_e + k] = Yp[i, cols[j]] + 0.5 * h * yc
                state[o_f + k] = yc
        state[0] = 1.0
        return OK
    # D_k = Y_p,k - w Y_c,k: trapezoid (w = h/2) on the first interval after an
    # anchor, Adams-Moulton 3 (w = 5h/12) after.
    w = 0.5 * h if state[0] == 1.0 else 5.0 * h / 12.0
    for i in range(n):
        for j in range(p):
            k = i * p + j
            yp = Yp[i, cols[j]]
            yc = Yc[i, cols[j]]
            state[o_s + k] = a * state[o_s + k] + c * (yp - w * yc - state[o_e + k])
            state[o_e + k] = yp + (2.0 * h / 3.0) * yc - (h / 12.0) * state[o_f + k]
            state[o_f + k] = yc
        state[o_t + i] = a * state[o_t + i] + (1.0 - a) * tau[i]
    state[0] = 2.0
    return OK


@njit(cache=True)
def momentum_filter_packed(state, q, v, tau, R, Z, cols):
    """momentum_filter_step with its constants and scratch packed in one real
    and one complex buffer (numba's per-argument dispatch cost dominates a
    20-argument call; see MomentumFilter._pack for the layout)."""
    n = q.shape[0]
    pa = int(R[0])
    o = 1
    consts = R[o : o + 3]
    o += 3
    jm = R[o : o + 5]
    o += 5
    m = (n + 1) * C_WIDTH
    Cn = R[o : o + m].reshape((n + 1, C_WIDTH))
    o += m
    Yp = R[o : o + n * pa].reshape((n, pa))
    o += n * pa
    Yc = R[o : o + n * pa].reshape((n, pa))
    m = (n + 1) * W_WIDTH
    Wc = Z[:m].reshape((n + 1, W_WIDTH))
    o = m
    YWc = Z[o : o + 60 * n].reshape((n, 6, 10))
    o += 60 * n
    Sc = Z[o : o + 10 * n * n].reshape((n, 10 * n))
    o += 10 * n * n
    qc = Z[o : o + n]
    zc = Z[o + n : o + 2 * n]
    vc = Z[o + 2 * n : o + 3 * n]
    return momentum_filter_step(
        state, q, v, tau, consts, cols, Cn, Wc, YWc, Sc, qc, zc, vc, jm, Yp, Yc
    )  # fmt: skip


@njit(cache=True)
def momentum_filter_state(state, x, tau, R, Z, cols):
    """momentum_filter_packed on a state vector x = [q; v] (2N)."""
    n = tau.shape[0]
    return momentum_filter_packed(state, x[:n], x[n:], tau, R, Z, cols)
