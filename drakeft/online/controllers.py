"""The adaptive finite-time controller (eqs. 25, 27, 29) as a plain class.

``AdaptiveFiniteTimeController`` runs the whole control step, (25), S_r, (29) and
(27), in one compiled kernel that writes into preallocated arrays: nothing is
allocated per call, and nothing of Drake's systems framework is involved, so it
can be called from a real robot's torque callback (libfranka, ur_rtde, the
Baxter SDK) as well as from the LeafSystem
``drakeft.systems.controllers.AdaptiveFiniteTimeController``, which wraps this
class (one implementation) and keeps Phi_hat and tau in its Context's discrete
state.

Error signals (25) with the sign of qdot_r corrected (NOTES.md):

    e_q = q - q_d,  qdot_r = qdot_d - lambda e_q,  qddot_r = qddot_d - lambda edot_q,
    e_s = qdot - qdot_r = edot_q + lambda e_q.

Two discretizations of (27), (29) with control period h
---------------------------------------------------------
``"explicit"`` (the paper reproduction's): at t_k,

    Phi_k+1 = prox_QB(Phi_k - h Gamma_d S_r^T e_s),                          (29)
    tau_k   = -K1 e_s + S_r Phi_k+1 + tau_r(e_s),                            (27)

where prox_QB(y) = QB + max(0, 1 - h Gamma_d/||y - QB||)(y - QB) is the implicit
(chattering-free) step of the leakage toward QB = Q B_c (drakeft.laws). Frozen
along the trajectory (M, S_r constant, C neglected), with dPhi = Phi_hat - Phi_r
and D = K1 (+ K2/epsilon inside the boundary layer) the error obeys

    e_k+1 = e_k + h M^-1 (-(D + h Gamma_d S_r S_r^T) e_k + S_r dPhi_k),
    dPhi_k+1 = dPhi_k - h Gamma_d S_r^T e_k.

Its damping is stable only while h lambda_max(M^-1 D) < 2, and the gradient
term closes an integral loop of "stiffness" Gamma_d S_r S_r^T through the
(light) wrist inertia: on Baxter with the paper's gains the sampled spectral
radius is 10.6 at 1 kHz (1.0 at 2 kHz).

``"sample_rate_aware"``: the damping (with the robust term's linear part) and
the gradient term act on *predicted* sliding errors instead of e_s at t_k, as
stable-PD control does for a PD law (Tan, Liu and Turk, 2011). Over one hold
interval the model of the error is, with inertia M_hat and the current
estimate (C neglected),

    M_hat (e_k+1 - e_s) = h (tau_k - S_r Phi_k).

The step is a Lie splitting of the backward-Euler step of that model into its
dissipative part and its adaptive part:

    (M_hat + h D_k) e_D = M_hat e_s                  damping, implicit
    (M_hat + h^2 Gamma_d S_r S_r^T) e_G = M_hat e_D  gradient, implicit given e_D
    Phi_k+1 = prox_QB(Phi_k - h Gamma_d S_r^T e_G),                          (29')
    tau_k   = -D_k e_D + S_r Phi_k+1,                                        (27')

where e_D is the error predicted after the damping torque -h D_k e_D alone and
e_G the one predicted after the gradient's torque change -h Gamma_d S_r S_r^T e_G
as well (M_hat e_s - h D e_D = M_hat e_D), so the gradient term of (29) is
applied implicitly, through its effect on the next torque. D_k = K1 + K2/rho_k
with rho_k = max(||e_s||, epsilon) (boundary layer) or ||e_s|| ("sign"), D_k =
K1 ("none"): the robust term is -K2 e_D/rho_k, its gain lagged by one step. S_r
and M_hat are evaluated at the middle of the hold interval, at
(q + h/2 qdot, qdot + h/2 qddot_r, qdot_r + h/2 qddot_r, qddot_r): the torque
is held over [t_k, t_k + h], and its model term is matched best there (on
Baxter at 1 kHz, 10-s runs: tracking RMSE 1.54e-5 rad with it, 2.19e-5 without,
against 1.03e-5 for the explicit law at 2 kHz).

Frozen along the trajectory (drakeft.laws.ft_sampled_closed_loop_matrix), with
P1 = (M_hat + h D)^-1 M_hat and P2 = (M_hat + h^2 Gamma_d S_r S_r^T)^-1 M_hat P1,

    e_k+1 = e_k + h M^-1 (-D P1 e_k - h Gamma_d S_r S_r^T P2 e_k + S_r dPhi_k),
    dPhi_k+1 = dPhi_k - h Gamma_d S_r^T P2 e_k.

For one joint (inertia M, gain k, regressor s, M_hat = r M, kappa = h k/M,
w = h^2 Gamma_d s^2/M) the Jury conditions are kappa P1 < 2 and
2 kappa P1 + w P2 < 4 with P1 = r/(r + kappa), P2 = P1 r/(r + w): they hold for
every h > 0 when r <= 1 (and r = 1 is exact), and for overestimates
r < 2 - kappa + sqrt(kappa^2 + 4) (at least 2); M_hat -> 0 removes all
feedback. On Baxter with the paper's gains and M_hat = M, the spectral radius
along the trajectory is 1 (to rounding; the unseen parameter directions) at
2 kHz, 1 kHz and 500 Hz, and 2.16 at 250 Hz. Measured in closed loop (30-s
runs from Phi_hat(0) = 0, benchmarks/rate_study.py): converged at 1 kHz
(relative error 7.2e-14, tracking RMSE 1.35e-5 rad); at 500 Hz only with
``nominal_parameters`` (the URDF's inertia for M_hat: 1.6e-13, 3.2e-5 rad); the
early transient, not the frozen loop, decides (docs/DEVELOPMENT.md).

The inertia model is M_hat = M(q; QB_k) + mu h diag(K1): the arm's mass
matrix for the parameter target QB = Q B_c (or for fixed ``nominal_parameters``,
e.g. the URDF's), computed in the kernel from the same Newton-Euler pass as S_r
(see ``inertia``), plus a floor mu h K1 (``inertia_floor`` = mu, 1/2 by default)
that keeps feedback while QB(0) = 0 carries no inertia. QB rather than Phi_hat:
Q B_c is the estimator's regularized least-squares solution, shrunk toward 0
while the data are poor, whereas Phi_hat is driven by the gradient term and
overshoots early (measured on Baxter, 10-s runs: at 1 kHz both converge, RMSE
1.540e-5 / 1.541e-5 rad; an earlier, coupled variant of this step diverged
within 0.5 s with M(q; Phi_hat) and converged with M(q; QB); neither source
is stable at 667 Hz or 500 Hz without a prior). If M(q; QB) + floor is not
positive definite (an early, poor target), the floor alone is used. With the floor alone
(r = mu kappa for one joint) the sufficient condition above holds while
h k/M < 4.8 for mu = 1/2, 2.4 times the explicit limit of 2.

Limits: M_hat -> infinity gives back the explicit scheme exactly (e_D = e_G =
e_s, and the mid-interval shift aside), and h -> 0 gives e_D, e_G = e_s + O(h)
and the regressor at the sample itself, i.e. the continuous-time laws (27),
(29); the floor vanishes with h as well.

Latency per call (benchmarks/bench_online.py, Baxter, 43 base parameters, the
2-core development VM shared with other jobs, load average 11-14; medians over
5 rounds of 5000 calls): explicit p50 5.1-5.2 us, p99 9-20 us;
sample-rate-aware p50 7.0-7.2 us, p99 16-27 us (8.9 us at p99 on the quiet
machine, load 1.2). The explicit step is one Newton-Euler pass (2.4 us) plus
O(N P) work; the sample-rate-aware step adds the mass matrix (O(N^2) spatial
products), S_r S_r^T (O(N^2 P)) and three 7 x 7 Cholesky factorizations. The
high percentiles above p99 (milliseconds) are preemption on the shared machine.

Layer: numerics. Imports no pydrake (drakeft.kernels, numpy, numba): usable in a
robot's control callback without Drake.
"""

from __future__ import annotations

import math
import sys

import numba
import numpy as np

from drakeft.kernels.slotine_li import slotine_li_kernel

__all__ = [
    "AdaptiveFiniteTimeController",
    "JointTermFeedforward",
    "DISCRETIZATIONS",
    "LEAKAGE_SIGN",
    "LEAKAGE_STEPS",
    "ROBUST_TERMS",
    "mass_matrix_kernel",
    "sliding_errors",
    "leakage_step_kernel",
    "torque_kernel",
]

ROBUST_TERMS = ("sign", "boundary_layer", "none")
LEAKAGE_STEPS = ("implicit", "explicit")
DISCRETIZATIONS = ("explicit", "sample_rate_aware")
_ROBUST_CODE = {"none": 0, "sign": 1, "boundary_layer": 2}

#: Sign of the leakage of (29): +1 pulls Phi_hat toward Q B_c (derived from
#: Appendix B). The printed sign of (29) is -1; it pushes Phi_hat away (tests
#: pass -1 to check that they would catch it).
LEAKAGE_SIGN = 1.0

# Layout of the constant gain vector (N = joints): K1 at [0, N), K2 at [N, 2N),
# then the scalars below at 2N + offset.
_G_LAMBDA, _G_GAMMA, _G_EPS, _G_ROBUST, _G_IMPLICIT, _G_SRA, _G_FLOOR, _G_NOMINAL = (
    range(8)
)
_NUM_SCALARS = 8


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
def _robust_scale(e, code, eps):  # pragma: no cover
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
            d[j, a] = C[j, 28 + a]  # s_j (drakeft.kernels.slotine_li._C_S)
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


@numba.njit(cache=True)
def _cholesky_in_place(A):  # pragma: no cover
    """Lower Cholesky factor of the SPD A in its lower triangle; False if A is
    not numerically positive definite."""
    n = A.shape[0]
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= A[j, k] * A[j, k]
        if not (s > 0.0):
            return False
        s = math.sqrt(s)
        A[j, j] = s
        for i in range(j + 1, n):
            t = A[i, j]
            for k in range(j):
                t -= A[i, k] * A[j, k]
            A[i, j] = t / s
    return True


@numba.njit(cache=True)
def _cholesky_solve_in_place(L, x):  # pragma: no cover
    n = L.shape[0]
    for i in range(n):
        s = x[i]
        for k in range(i):
            s -= L[i, k] * x[k]
        x[i] = s / L[i, i]
    for i in range(n - 1, -1, -1):
        s = x[i]
        for k in range(i + 1, n):
            s -= L[k, i] * x[k]
        x[i] = s / L[i, i]


@numba.njit(cache=True)
def _predicted_errors(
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
    if not _cholesky_in_place(A):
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
    _cholesky_in_place(A)  # SPD: M_hat SPD, D >= 0
    _cholesky_solve_in_place(A, e_D)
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
    _cholesky_in_place(A)  # SPD: M_hat SPD, S S^T PSD
    _cholesky_solve_in_place(A, e_G)
    return used_floor


@numba.njit(cache=True)
def _ft_control_step(
    x, xd, qdd_d, qb, gains, h, cols, sign, C, W, YW, S, work, mats, d, phi, tau
):  # pragma: no cover
    """One control step in place: on entry phi is Phi_hat_k, on exit phi is
    Phi_hat_k+1 and tau is tau_k (see the module docstring for both schemes).

    x = [q; qdot], xd = [q_d; qdot_d], qb = Q B_c (the parameter target); gains
    holds K1, K2 and the scalars _G_*; h is the step (s); C, W, YW are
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
    sliding_errors(q, v, xd[:n], xd[n:], qdd_d, g[_G_LAMBDA], v_r, vdot_r, e_s)
    if g[_G_SRA] > 0.0:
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
    c = h * g[_G_GAMMA]
    robust = int(g[_G_ROBUST])
    scale = _robust_scale(e_s, robust, g[_G_EPS])
    status = 0
    if g[_G_SRA] > 0.0:
        phi_model = gains[2 * n + _NUM_SCALARS :] if g[_G_NOMINAL] > 0.0 else qb
        phi_std = work[4 * n + p : 4 * n + p + 10 * n]
        e_G = work[8 * n + p + 10 * n : 9 * n + p + 10 * n]
        used_floor = _predicted_errors(
            K1, K2, scale, c, h, g[_G_FLOOR], S, cols, phi_model, C, W, phi_std,
            d, mats[0], mats[1], e_s, e_p, e_G,
        )  # fmt: skip
        status = -used_floor
        e_damp, e_grad = e_p, e_G
    else:
        e_damp, e_grad = e_s, e_s
    leakage_step_kernel(
        phi, S, cols, e_grad, qb, c, g[_G_IMPLICIT] > 0.0, sign, phi_next
    )  # (29)
    for j in range(p):
        phi[j] = phi_next[j]
    torque_kernel(K1, e_damp, scale, S, cols, phi, K2, tau)  # (27)
    return status


def _vector(name: str, value, n: int, positive: bool, allow_zero: bool = False):
    if np.iscomplexobj(value):
        raise ValueError(f"{name} must be real, got a complex array")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be numbers, got {str(value)[:80]}") from None
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise ValueError(f"{name} must have {n} entries, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    if positive:
        ok = arr >= 0 if allow_zero else arr > 0
        if not np.all(ok):
            bound = ">= 0" if allow_zero else "> 0"
            raise ValueError(f"{name} must be {bound}, got {arr.tolist()}")
    return np.ascontiguousarray(arr)


def _scalar(name: str, value, allow_zero: bool = False) -> float:
    if isinstance(value, complex) or np.iscomplexobj(value):
        raise ValueError(f"{name} must be real, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} must be finite and {bound}, got {value!r}")
    return v


_INPUT_NAMES = ("q", "qdot", "qdot_r", "qddot_r", "parameter_target")


def _is_instance(obj, class_name: str) -> bool:
    """isinstance(obj, drakeft.dynamics.<class_name>) without importing pydrake.

    drakeft.dynamics defines the class, so while it is not imported no object is
    an instance of it (and, in a process without Drake, it never is)."""
    dynamics = sys.modules.get("drakeft.dynamics")
    return dynamics is not None and isinstance(obj, getattr(dynamics, class_name))


def _check_regressor_and_base(regressor, base_parameters) -> None:
    """drakeft.dynamics.check_regressor_and_base, without importing pydrake."""
    if not _is_instance(regressor, "InertialRegressor"):
        raise ValueError(
            f"regressor must be an InertialRegressor, got {type(regressor).__name__}"
        )
    sys.modules["drakeft.dynamics"].check_regressor_and_base(regressor, base_parameters)


class AdaptiveFiniteTimeController:
    r"""The adaptive FT controller (27) with the FT adaptation law (29), no Drake.

        tau = -K1 e_s + S_r(qddot_r, qdot_r, qdot, q) Phi_hat_r + tau_r,   (27)
        tau_r = -K2 e_s / ||e_s||  (or its boundary-layer form),
        Phi_hat_r_dot = -Gamma_d (S_r^T e_s + (Phi_hat_r - QB)/||Phi_hat_r - QB||),
                                                                           (29)

    with the leakage sign that pulls Phi_hat_r toward QB = Q B_c (Appendix B),
    discretized "explicit"ly or "sample_rate_aware" (see the module docstring
    for the derivation). Two ways to call it:

    - ``torque(t, q, qdot, q_d, qdot_d, qddot_d, parameter_target=None)`` for a
      robot callback: keeps Phi_hat in this object, takes h = t - t_previous
      (``time_step`` on the first call or after ``reset``), returns tau (N m) as
      a view of an internal buffer that the next call overwrites;
    - ``step(x, xd, qddot_d, parameter_target, parameters, tau, h)``: the same
      law on caller-owned state (the LeafSystem's discrete state), in place.

    Per call: no allocation (inputs are copied into preallocated buffers); on
    Baxter with 43 parameters about 5 us (explicit) and 7 us
    (sample-rate-aware) at the median, p99 below 30 us on the shared VM (see
    the module docstring; benchmarks/bench_online.py prints the percentiles).
    The object holds scratch arrays (and shares the regressor's): use one
    object per thread.

    Args:
        regressor: drakeft.dynamics.InertialRegressor.
        base_parameters: drakeft.dynamics.BaseParameters, or None (all 10 N).
        K1: damping gains (N m s/rad), N positive numbers (or one).
        K2: robust-term gains (N m), N numbers >= 0.
        adaptation_gain: Gamma_d (parameter units per second), > 0.
        lambda_: lambda of (25) (1/s), > 0.
        time_step: nominal control period h (s), > 0.
        robust: "boundary_layer" (default), "sign" (literal) or "none".
        boundary_layer: epsilon (rad/s) of the boundary-layer robust term.
        leakage: "implicit" (default) or "explicit" step of the leakage of (29).
        discretization: "explicit" (default) or "sample_rate_aware".
        inertia_floor: mu of the floor mu h diag(K1) added to M_hat (kg m^2 per
            (N m s/rad * s)), >= 0; sample-rate-aware only. Keep it with a
            nominal prior too: the frozen analysis with M_hat = M prefers none
            (at 500 Hz on Baxter stable for K1 up to 16x the paper's without
            it, 1.25x with it), but the 500 Hz runs with the URDF's inertia and
            Phi_hat(0) = 0 diverged without it and converged with it.
        nominal_parameters: fixed parameters (P,) for M_hat (e.g. the URDF's,
            projected on the base parameters); None uses the parameter target QB.
        initial_parameters: Phi_hat_r(0); zeros by default (Section V-B).
    """

    def __init__(
        self,
        regressor,
        base_parameters=None,
        *,
        K1,
        K2,
        adaptation_gain: float,
        lambda_: float,
        time_step: float = 1e-3,
        robust: str = "boundary_layer",
        boundary_layer: float = 1.0,
        leakage: str = "implicit",
        discretization: str = "explicit",
        inertia_floor: float = 0.5,
        nominal_parameters=None,
        initial_parameters=None,
    ):
        _check_regressor_and_base(regressor, base_parameters)
        n = int(regressor.num_joints)
        p = int(base_parameters.num_base) if base_parameters is not None else 10 * n
        self._n, self._p = n, p
        self._regressor = regressor
        self._K1 = _vector("K1", K1, n, positive=True)
        self._K2 = _vector("K2", K2, n, positive=True, allow_zero=True)
        self._gamma = _scalar("adaptation_gain (Gamma_d)", adaptation_gain)
        self._lambda = _scalar("lambda", lambda_)
        self._h = _scalar("time_step", time_step)
        if robust not in ROBUST_TERMS:
            raise ValueError(
                f"robust term must be one of {ROBUST_TERMS}, got {robust!r}"
            )
        if leakage not in LEAKAGE_STEPS:
            raise ValueError(f"leakage must be one of {LEAKAGE_STEPS}, got {leakage!r}")
        if discretization not in DISCRETIZATIONS:
            raise ValueError(
                f"discretization must be one of {DISCRETIZATIONS}, got "
                f"{discretization!r}"
            )
        eps = (
            _scalar("boundary_layer", boundary_layer)
            if robust == "boundary_layer"
            else float(boundary_layer)
        )
        mu = _scalar("inertia_floor", inertia_floor, allow_zero=True)
        if (
            discretization == "sample_rate_aware"
            and mu == 0.0
            and (nominal_parameters is None)
        ):
            raise ValueError(
                "inertia_floor must be > 0 when M_hat comes from the target (Q B_c = 0 "
                "would give M_hat = 0 and no feedback)"
            )
        self._robust, self._leakage, self._discretization = (
            robust,
            leakage,
            discretization,
        )
        nominal = (
            np.zeros(0)
            if nominal_parameters is None
            else _vector("nominal_parameters", nominal_parameters, p, positive=False)
        )
        self._phi0 = (
            np.zeros(p)
            if initial_parameters is None
            else _vector("initial_parameters", initial_parameters, p, positive=False)
        )
        scalars = np.zeros(_NUM_SCALARS)
        scalars[_G_LAMBDA] = self._lambda
        scalars[_G_GAMMA] = self._gamma
        scalars[_G_EPS] = eps
        scalars[_G_ROBUST] = _ROBUST_CODE[robust]
        scalars[_G_IMPLICIT] = 1.0 if leakage == "implicit" else 0.0
        scalars[_G_SRA] = 1.0 if discretization == "sample_rate_aware" else 0.0
        scalars[_G_FLOOR] = mu
        scalars[_G_NOMINAL] = 1.0 if nominal.size else 0.0
        self._gains = np.concatenate([self._K1, self._K2, scalars, nominal])
        self._gains.setflags(write=False)
        cols = (
            np.asarray(base_parameters.column_indices, dtype=np.intp)
            if base_parameters is not None
            else np.arange(10 * n, dtype=np.intp)
        )
        self._cols = np.ascontiguousarray(cols)
        C, W, YW = regressor.kernel_arguments()
        self._C, self._W, self._YW = C, W, YW
        self._S = np.empty((n, 10 * n))
        self._work = np.zeros(9 * n + p + 10 * n)
        self._mats = np.zeros((2, n, n))
        self._d = np.zeros((n, 6))
        # torque()'s own state and input buffers
        self._phi = self._phi0.copy()
        self._tau = np.zeros(n)
        self._qb = self._phi0.copy()
        self._x = np.zeros(2 * n)
        self._xd = np.zeros(2 * n)
        self._qdd = np.zeros(n)
        self._t_last = None
        self.floor_fallbacks = 0
        self._warm_up()

    # ---- description -------------------------------------------------------------

    @property
    def num_joints(self) -> int:
        return self._n

    @property
    def num_parameters(self) -> int:
        """P, the size of Phi_hat and of the parameter target."""
        return self._p

    @property
    def time_step(self) -> float:
        return self._h

    @property
    def discretization(self) -> str:
        return self._discretization

    @property
    def initial_parameters(self) -> np.ndarray:
        return self._phi0.copy()

    # ---- the law ---------------------------------------------------------------

    def step(self, x, xd, qddot_d, parameter_target, parameters, tau, h=None) -> int:
        """One control step on caller-owned state, in place.

        Args:
            x: [q; qdot] (rad, rad/s), (2N,) contiguous float64.
            xd: [q_d; qdot_d] (rad, rad/s), (2N,).
            qddot_d: (rad/s^2), (N,).
            parameter_target: Q B_c from the estimator, (P,).
            parameters: Phi_hat_k on entry, Phi_hat_k+1 on exit, (P,), writable.
            tau: receives tau_k (N m), (N,), writable.
            h: step (s); ``time_step`` if None.

        Returns 0, or -1 when the sample-rate-aware step fell back to the floor
        inertia (M(q; QB) + floor not positive definite).

        Raises:
            ValueError: a non-finite input (nothing is written then).
        """
        code = self._kernel(x, xd, qddot_d, parameter_target, parameters, tau, h)
        if code > 0:
            self._raise_not_finite(code, x, xd, qddot_d)
        return code

    def kernel_constants(self, h=None, sign=LEAKAGE_SIGN) -> tuple:
        """The arguments of _ft_control_step between its inputs (x, xd, qdd_d,
        qb) and its state (phi, tau): gains, step h, columns, leakage sign,
        chain data and workspaces (bind them once on a hot path)."""
        return (
            self._gains, self._h if h is None else h, self._cols, sign, self._C,
            self._W, self._YW, self._S, self._work, self._mats, self._d,
        )  # fmt: skip

    def _kernel(self, x, xd, qdd_d, qb, phi, tau, h=None, sign=LEAKAGE_SIGN) -> int:
        """The kernel call (no checks); returns its code (see _ft_control_step)."""
        code = _ft_control_step(
            x, xd, qdd_d, qb, *self.kernel_constants(h, sign), phi, tau
        )
        if code < 0:
            self.floor_fallbacks += 1
        return code

    def torque(
        self, t: float, q, qdot, q_d, qdot_d, qddot_d, parameter_target=None
    ) -> np.ndarray:
        """tau (N m) at time t (s) for a robot callback; advances Phi_hat.

        q, qdot, q_d, qdot_d, qddot_d: (N,) in rad, rad/s, rad/s^2.
        parameter_target: Q B_c (P,) from the estimator; None keeps the last one
        given (initially Phi_hat(0)). h = t - t_previous, ``time_step`` on the
        first call. Returns a view of an internal buffer (copy it to keep it).

        Raises:
            ValueError: t not after the previous call's, or a non-finite input.
        """
        n = self._n
        t = float(t)
        if self._t_last is None:
            h = self._h
        else:
            h = t - self._t_last
            if not (h > 0.0 and math.isfinite(h)):
                raise ValueError(
                    f"t must increase between calls: got {t} after {self._t_last}"
                )
        x, xd = self._x, self._xd
        x[:n] = q
        x[n:] = qdot
        xd[:n] = q_d
        xd[n:] = qdot_d
        self._qdd[:] = qddot_d
        if parameter_target is not None:
            self._qb[:] = parameter_target
        self.step(x, xd, self._qdd, self._qb, self._phi, self._tau, h)
        self._t_last = t
        return self._tau

    def estimate(self) -> np.ndarray:
        """Phi_hat (P,) of ``torque``'s internal state (a view)."""
        return self._phi

    def reset(self, parameters=None) -> None:
        """Restarts ``torque``'s clock; Phi_hat <- parameters (or Phi_hat(0))."""
        self._t_last = None
        self._phi[:] = self._phi0 if parameters is None else parameters
        self._qb[:] = self._phi
        self._tau[:] = 0.0

    def errors(self, q, v, q_d, v_d, qdd_d):
        """(e_q, qdot_r, qddot_r, e_s) of eq. (25), corrected sign."""
        n = self._n
        v_r, vdot_r, e_s = np.empty(n), np.empty(n), np.empty(n)
        args = (np.ascontiguousarray(a, dtype=float) for a in (q, v, q_d, v_d, qdd_d))
        sliding_errors(*args, self._lambda, v_r, vdot_r, e_s)
        return np.asarray(q) - np.asarray(q_d), v_r, vdot_r, e_s

    def inertia(self, q, parameters=None) -> np.ndarray:
        """M(q; Phi) (N x N, kg m^2) for parameters Phi in this controller's
        coordinates (Phi_hat of ``torque`` if None), by mass_matrix_kernel."""
        q = np.ascontiguousarray(q, dtype=float)
        if q.shape != (self._n,) or not np.all(np.isfinite(q)):
            raise ValueError(f"q must be {self._n} finite numbers, got {q}")
        phi = self._phi if parameters is None else parameters
        phi_std = np.zeros(10 * self._n)
        phi_std[self._cols] = phi
        z = np.zeros(self._n)
        slotine_li_kernel(q, z, z, z, self._C, self._S, self._W, self._YW)
        out = np.empty((self._n, self._n))
        mass_matrix_kernel(self._C, self._W, phi_std, np.zeros((self._n, 6)), out)
        return out

    # ---- internals ---------------------------------------------------------------

    def _raise_not_finite(self, code, x, xd, qdd_d):
        n = self._n
        if code == 5:
            raise ValueError("parameter_target must be finite")
        _, v_r, vdot_r, _ = self.errors(x[:n], x[n:], xd[:n], xd[n:], qdd_d)
        value = (x[:n], x[n:], v_r, vdot_r)[code - 1]
        raise ValueError(f"{_INPUT_NAMES[code - 1]} must be finite, got {value}")

    def _warm_up(self) -> None:
        """Compiles (or loads from numba's cache) the kernel for writable and
        read-only inputs (Drake's port values are read-only), so that the first
        call in a control loop or a timed simulation does not pay for it."""
        n, p = self._n, self._p
        for ro in (False, True):
            z = np.zeros(2 * n)
            qdd, qb = np.zeros(n), self._phi0.copy()
            if ro:
                for a in (z, qdd, qb):
                    a.setflags(write=False)
            self._kernel(z, z, qdd, qb, np.zeros(p), np.zeros(n))
        self.floor_fallbacks = 0


#: Codes of the joint terms in JointTermFeedforward (drakeft.dynamics.JointModel).
_TERM_CODE = {"viscous": 0, "coulomb": 1, "offset": 2, "armature": 3}


class JointTermFeedforward:
    r"""The joint-term part of the Slotine-Li feedforward, from the estimate.

    When the estimator's model (drakeft.dynamics.DynamicRegressor) has joint
    terms, its parameters are Phi_e = [Phi_inertial; theta_f], and the plant's
    torque balance is M qddot + C qdot + g + f(qdot) = tau with

        f_i(v) = f_v,i v_i + f_c,i phi(v_i) + f_o,i + I_a,i vdot_i,
        phi(v) = tanh(v / v_s)  (sign(v) for v_s = 0),

    the model's own smoothing (JointModel, the plant's CoulombFriction). The
    inertial part is compensated by the adaptive controller's S_r Phi_hat_r
    (27); this adds, evaluated at the reference of (25),

        tau_f = Y_f(qdot_r, qddot_r) theta_hat_f
              = f_v qdot_r + f_c phi(qdot_r) + f_o + I_a qddot_r,          (27f)

    with theta_hat_f the estimator's reported estimate (its joint-term base
    parameters; an armature column that the base-parameter reduction merged
    into an inertial one, e.g. "Izz(link 1) + Ia(joint 1)", is already in
    S_r Phi_hat_r and is not repeated here).

    Stability (the argument relied on). With qdot = qdot_r + e_s, the closed
    loop of (27) + (27f) is

        M e_s_dot + C e_s + K1 e_s - tau_r
            = S_r dPhi_r + Y_f dtheta_f - [f_v e_s + f_c (phi(qdot) - phi(qdot_r))],

    with dPhi_r = Phi_hat_r - Phi_r and dtheta_f = theta_hat_f - theta_f. The
    bracket is dissipative: e_s^T f_v e_s >= 0 and, phi being non-decreasing,
    (phi(qdot_i) - phi(qdot_r,i)) e_s,i >= 0 (f_v, f_c >= 0). So with
    V = 1/2 e_s^T M e_s + 1/(2 Gamma_d) ||dPhi_r||^2 the derivative gains the
    term -e_s^T bracket <= 0 on top of (29)'s analysis, and the only new input
    is Y_f dtheta_f: bounded (Y_f is bounded along a bounded reference, and so
    is theta_hat_f once the estimator's information is positive definite), and
    zero from the estimator's finite convergence time on (Theorem 2: theta_hat_f
    = theta_f exactly without noise). Before that, K1 and the robust term K2
    bound e_s (input-to-state stable in the bounded input); after it, the
    paper's argument for (27), (29) applies unchanged, with the extra
    dissipation. Evaluating at qdot_r rather than at the measured qdot keeps
    the steep phi(v) out of the sampled loop (phi'(0) = 1/v_s would act as a
    sampled positive feedback of gain f_c/v_s through phi(qdot_k)) and keeps the
    velocity noise out of the torque.

    Args:
        model: the estimator's drakeft.dynamics.DynamicRegressor.
        base_parameters: its BaseParameters, or None (all its parameters).
        lambda_: lambda of (25) (1/s), > 0.
    """

    def __init__(self, model, base_parameters=None, *, lambda_: float):
        if not _is_instance(model, "DynamicRegressor"):
            raise ValueError(
                f"model must be a DynamicRegressor, got {type(model).__name__}"
            )
        n = int(model.num_joints)
        p = int(model.num_parameters)
        if base_parameters is None:
            cols = np.arange(p, dtype=np.intp)
        else:
            if base_parameters.num_standard != p:
                raise ValueError(
                    f"base_parameters reduce {base_parameters.num_standard} "
                    f"parameters, the model has {p}"
                )
            cols = np.asarray(base_parameters.column_indices, dtype=np.intp)
        self._n = n
        self._num_estimate = int(cols.size)
        self._lambda = _scalar("lambda", lambda_)
        jm = model.joint_model
        self._vs = float(jm.coulomb_velocity)
        terms = jm.terms
        index, code, joint = [], [], []
        for k, c in enumerate(cols):
            if c < 10 * n:
                continue
            t, j = divmod(int(c) - 10 * n, n)
            index.append(k)
            code.append(_TERM_CODE[terms[t]])
            joint.append(j)
        self._index = np.asarray(index, dtype=np.intp)
        self._code = np.asarray(code, dtype=np.intp)
        self._joint = np.asarray(joint, dtype=np.intp)
        names = (
            model.parameter_names
            if base_parameters is None
            else tuple(base_parameters.names)
        )
        self._names = tuple(names[k] for k in index)

    @property
    def num_joints(self) -> int:
        return self._n

    @property
    def num_estimate(self) -> int:
        """Size of the estimator's estimate this reads."""
        return self._num_estimate

    @property
    def parameter_names(self) -> tuple[str, ...]:
        """The estimate's joint-term parameters this uses, in order."""
        return self._names

    def columns(self, v_r, vdot_r) -> np.ndarray:
        """Y_f (N x F): the joint-term columns at (qdot_r, qddot_r)."""
        n = self._n
        v_r = np.asarray(v_r, dtype=float)
        vdot_r = np.asarray(vdot_r, dtype=float)
        Y = np.zeros((n, self._index.size))
        for f, (c, j) in enumerate(zip(self._code, self._joint, strict=True)):
            if c == 0:
                Y[j, f] = v_r[j]
            elif c == 1:
                Y[j, f] = (
                    math.tanh(v_r[j] / self._vs) if self._vs > 0 else np.sign(v_r[j])
                )
            elif c == 2:
                Y[j, f] = 1.0
            else:
                Y[j, f] = vdot_r[j]
        return Y

    def torque(self, q, qdot, q_d, qdot_d, qddot_d, estimate) -> np.ndarray:
        """tau_f (N m, (N,)) of (27f) for the estimator's ``estimate``."""
        n = self._n
        est = np.asarray(estimate, dtype=float)
        if est.shape != (self._num_estimate,):
            raise ValueError(
                f"estimate must have {self._num_estimate} entries, got {est.shape}"
            )
        args = [np.ascontiguousarray(a, dtype=float) for a in (q, qdot, q_d, qdot_d)]
        qdd = np.ascontiguousarray(qddot_d, dtype=float)
        v_r, vdot_r, e_s = np.empty(n), np.empty(n), np.empty(n)
        sliding_errors(*args, qdd, self._lambda, v_r, vdot_r, e_s)
        return self.columns(v_r, vdot_r) @ est[self._index]
