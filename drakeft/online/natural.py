"""The natural adaptive law on per-link pseudo-inertias (Lee, Kwon, Park 2018).

Layer: online. numpy and math (and the kernels of drakeft.kernels.natural) only:
no pydrake, and nothing of drakeft that imports it (tests/online/test_natural_law.py
checks this in a subprocess that blocks pydrake's import), so a robot's torque
callback can use it.

Pseudo-inertia
--------------
Link i's 10 parameters (drakeft.dynamics' order, inertia about the body origin
Bo, in the body frame B)

    phi = [m, m cx, m cy, m cz, Ixx, Ixy, Ixz, Iyy, Iyz, Izz]

map one to one and linearly onto the symmetric 4 x 4 pseudo-inertia

    P = [[Sigma, h], [h^T, m]],  h = m c,  Sigma = tr(I_o)/2 1 - I_o,
    (I_o = tr(Sigma) 1 - Sigma),

the second moment P = int [r; 1][r; 1]^T dm of the mass density (Wensing,
Kim and Slotine, RA-L 2017). P is positive definite exactly when the link is
physically consistent: m > 0 and the principal moments I_1, I_2, I_3 of the
inertia about the centre of mass obey the strict triangle inequalities
I_j + I_k > I_l (the Schur complement Sigma - h h^T/m = Sigma_c has the
eigenvalues (I_j + I_k - I_l)/2); ``is_physically_consistent`` is that closed
form. A rigid change of the link frame, r' = R r + p, and a change of length
unit, r' = k r, are both P' = T P T^T with T = [[R, p], [0, 1]] or
diag(k, k, k, 1).

The law
-------
With the Slotine-Li regressor S_r (N x 10N, S_r Phi = M qddot_r + C qdot_r + g)
and the sliding error s = qdot - qdot_r, the tracking part of the Lyapunov
function V = s^T M s / 2 + sum_i gamma_i d(P_i || P_hat_i) has the rate
-s^T K s + sum_i y_i^T (phi_hat_i - phi_i), y_i = S_r,i^T s (the link's 10
columns). B_i = ``regressor_dual(y_i)`` is the symmetric 4 x 4 matrix with
<B_i, P(phi)> = y_i^T phi for every phi. With the Bregman divergence of
-log det,

    d(P || P_hat) = log det P_hat - log det P + tr(P_hat^-1 P) - 4,

the law

    dP_hat/dt = -(1/gamma) P_hat B P_hat,  i.e.  d(P_hat^-1)/dt = B / gamma,

makes gamma d/dt d(P || P_hat) = -<B, P_hat - P>, so dV/dt = -s^T K s
(Lee, Kwon and Park, IROS 2018). It is the Euclidean law
dphi_hat/dt = -Gamma y with the gradient taken in the affine-invariant metric
of the positive definite cone instead of a fixed gain.

Two discrete steps (c = h / gamma, h the step in s):

- ``exponential``: P+ = P^1/2 expm(-c P^1/2 B P^1/2) P^1/2, computed as
  L expm(-c L^T B L) L^T with the Cholesky factor P = L L^T (the same matrix:
  L = P^1/2 U with U orthogonal), the exponential by a Jacobi
  eigendecomposition of the 4 x 4 symmetric L^T B L. Positive definite for
  every c in exact arithmetic. In floating point a step that scales an
  eigenvalue by more than e^``max_log_step`` is shortened along the same
  geodesic (c -> max_log_step / max|lambda|; the eigenvalues of L^T B L are
  those of P B, invariant under P -> T P T^T, so this keeps the invariance),
  and a step whose result fails its Cholesky factorization is halved (at most
  ``drakeft.kernels.natural.HALVINGS`` times, then the link is held) and counted.
- ``mirror``: P+^-1 = P^-1 + c B, the exact solution for B constant over the
  step, kept when the Cholesky factorization of P^-1 + c B succeeds, else the
  exponential step is taken (counted as a fallback).

Both are invariant: with P' = T P T^T and B' = T^-T B T^-1 (the dual of the
transformed regressor), P'+ = T P+ T^T exactly, while the Euclidean step
phi+ = phi - c y with a fixed gain is not (``euclidean_step``; compare in
tests/online/test_natural_law.py).

Latency per call (benchmarks/bench_natural.py, Baxter, 7 links, 3 rounds of
3000 calls, the 2-core VM shared with other jobs, load average 5.9): the
update alone (y, duals, step) exponential p50 10.1 us, p99 14.9 us; mirror
p50 4.4 us, p99 6.9 us; with the Newton-Euler pass for S_r, 12.0 / 18.3 us
(exponential) and 6.0 / 10.0 us (mirror), against 17.6 / 31.5 us for the FT
estimator's update (43 base parameters) in the same run. The mirror step is
the cheaper (two 4 x 4 Cholesky factorizations and inverses per link instead
of a Cholesky factorization and a Jacobi eigendecomposition); it fell back to
the exponential step on none of those samples.
"""

from __future__ import annotations

import numpy as np

from drakeft.kernels.controllers import sliding_errors
from drakeft.kernels.natural import (
    dual_into,
    natural_step_kernel,
    natural_update_kernel,
    parameters_into,
)

__all__ = [
    "NaturalAdaptiveLaw",
    "NaturalSlotineLi",
    "STEPS",
    "euclidean_step",
    "is_physically_consistent",
    "log_det_divergence",
    "natural_lyapunov",
    "natural_rate",
    "phi_from_pseudo_inertia",
    "pseudo_inertia",
    "regressor_dual",
    "sliding_error",
    "sphere_guess",
]

STEPS = ("exponential", "mirror")


# ---- the 10 parameters <-> P map (plain numpy) ------------------------------------


def pseudo_inertia(phi) -> np.ndarray:
    """P (..., 4, 4) from link parameters phi (..., 10) (drakeft.dynamics order:
    m, m c, I_o about the body origin in the body frame)."""
    phi = np.asarray(phi, dtype=float)
    if phi.shape[-1] != 10:
        raise ValueError(f"phi must have 10 entries per link, got shape {phi.shape}")
    m, h = phi[..., 0], phi[..., 1:4]
    ixx, ixy, ixz, iyy, iyz, izz = (phi[..., k] for k in range(4, 10))
    half_trace = 0.5 * (ixx + iyy + izz)
    P = np.zeros(phi.shape[:-1] + (4, 4))
    P[..., 0, 0] = half_trace - ixx
    P[..., 1, 1] = half_trace - iyy
    P[..., 2, 2] = half_trace - izz
    P[..., 0, 1] = P[..., 1, 0] = -ixy
    P[..., 0, 2] = P[..., 2, 0] = -ixz
    P[..., 1, 2] = P[..., 2, 1] = -iyz
    P[..., :3, 3] = h
    P[..., 3, :3] = h
    P[..., 3, 3] = m
    return P


def phi_from_pseudo_inertia(P) -> np.ndarray:
    """The inverse of ``pseudo_inertia``: phi (..., 10) from P (..., 4, 4)
    (its symmetric part)."""
    P = np.asarray(P, dtype=float)
    if P.shape[-2:] != (4, 4):
        raise ValueError(f"P must be 4 x 4 per link, got shape {P.shape}")
    P = 0.5 * (P + np.swapaxes(P, -1, -2))
    S = P[..., :3, :3]
    tr = S[..., 0, 0] + S[..., 1, 1] + S[..., 2, 2]
    out = np.empty(P.shape[:-2] + (10,))
    out[..., 0] = P[..., 3, 3]
    out[..., 1:4] = P[..., :3, 3]
    out[..., 4] = tr - S[..., 0, 0]
    out[..., 5] = -S[..., 0, 1]
    out[..., 6] = -S[..., 0, 2]
    out[..., 7] = tr - S[..., 1, 1]
    out[..., 8] = -S[..., 1, 2]
    out[..., 9] = tr - S[..., 2, 2]
    return out


def regressor_dual(y) -> np.ndarray:
    """B (..., 4, 4) symmetric with <B, pseudo_inertia(phi)> = y . phi for
    every phi, from the regressor row combination y (..., 10) (N m per
    parameter unit, e.g. a link's columns of S_r^T s)."""
    y = np.asarray(y, dtype=float)
    if y.shape[-1] != 10:
        raise ValueError(f"y must have 10 entries per link, got shape {y.shape}")
    B = np.zeros(y.shape[:-1] + (4, 4))
    dual_into(y.reshape(-1, 10), B.reshape(-1, 4, 4))
    return B


def is_physically_consistent(phi, tol: float = 0.0) -> np.ndarray:
    """Closed form (no 4 x 4 eigenvalues): m > tol and the principal moments of
    the inertia about the centre of mass satisfy I_j + I_k - I_l > tol (strict
    triangle inequalities, kg m^2). phi (..., 10) -> bool (...)."""
    phi = np.asarray(phi, dtype=float)
    m = phi[..., 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        c = phi[..., 1:4] / m[..., None]
    I_o = np.zeros(phi.shape[:-1] + (3, 3))
    for (a, b), k in zip(
        ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)), range(4, 10), strict=True
    ):
        I_o[..., a, b] = I_o[..., b, a] = phi[..., k]
    # parallel axis: I_c = I_o - m (|c|^2 1 - c c^T)
    cc = np.einsum("...i,...j->...ij", c, c)
    c2 = np.einsum("...i,...i->...", c, c)
    I_c = I_o - m[..., None, None] * (c2[..., None, None] * np.eye(3) - cc)
    ok = np.isfinite(I_c).all(axis=(-1, -2)) & (m > tol)
    moments = np.linalg.eigvalsh(np.where(ok[..., None, None], I_c, np.eye(3)))
    total = moments.sum(axis=-1)
    # I_j + I_k - I_l = total - 2 I_l, smallest for the largest I_l
    return ok & (total - 2.0 * moments[..., -1] > tol)


def log_det_divergence(P_true, P_hat) -> np.ndarray:
    """d(P || P_hat) = log det P_hat - log det P + tr(P_hat^-1 P) - 4, per link
    (..., 4, 4) -> (...); the Bregman divergence of -log det (>= 0, 0 iff
    equal). P_true must be positive definite."""
    P_true = np.asarray(P_true, dtype=float)
    P_hat = np.asarray(P_hat, dtype=float)
    _, ld_hat = np.linalg.slogdet(P_hat)
    _, ld_true = np.linalg.slogdet(P_true)
    tr = np.trace(np.linalg.solve(P_hat, P_true), axis1=-2, axis2=-1)
    return ld_hat - ld_true + tr - 4.0


def natural_lyapunov(s, M, P_true, P_hat, gamma) -> float:
    """V = s^T M s / 2 + sum_i gamma_i d(P_i || P_hat_i) (J), the Lyapunov
    function of Slotine-Li control with the natural law; s (n,), M (n, n) the
    true mass matrix, P_true, P_hat (N, 4, 4), gamma one or N."""
    s = np.asarray(s, dtype=float)
    d = log_det_divergence(P_true, P_hat)
    return float(0.5 * s @ np.asarray(M, dtype=float) @ s + np.sum(gamma * d))


def natural_rate(P, B, gamma) -> np.ndarray:
    """dP/dt = -(1/gamma) P B P (continuous-time law), (..., 4, 4)."""
    P = np.asarray(P, dtype=float)
    g = np.asarray(gamma, dtype=float)
    if g.ndim:
        g = g[..., None, None]
    return -(P @ np.asarray(B, dtype=float) @ P) / g


def euclidean_step(phi, y, c) -> np.ndarray:
    """The Euclidean gradient step phi+ = phi - c y with a fixed (identity)
    gain, the law that the natural law replaces (not invariant, and free to
    leave the physical set). phi, y (..., 10), c = h / gamma (s per gain unit)."""
    c = np.asarray(c, dtype=float)
    if c.ndim:
        c = c[..., None]
    return np.asarray(phi, dtype=float) - c * np.asarray(y, dtype=float)


# ---- the law as a class ---------------------------------------------------------


def _gains(name: str, value, n: int) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be numbers, got {value!r}") from None
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise ValueError(f"{name} must have 1 or {n} entries, got shape {arr.shape}")
    if not (np.all(np.isfinite(arr)) and np.all(arr > 0)):
        raise ValueError(f"{name} must be finite and > 0, got {arr.tolist()}")
    return np.ascontiguousarray(arr)


class NaturalAdaptiveLaw:
    r"""The natural adaptive law for N links: P_hat_i+ from (S_r, s, h).

        dP_hat_i/dt = -(1/gamma_i) P_hat_i B_i P_hat_i,  B_i = dual(S_r,i^T s),

    discretized by the exponential-map step (default) or the mirror step (see
    the module docstring). ``update(P, S_r, s, h)`` works in place on
    caller-owned P (N, 4, 4) and allocates nothing; ``parameters(P)`` gives the
    10 N standard parameters for the controller's torque S_r Phi_hat.

    Args:
        num_links: N.
        adaptation_gain: gamma (one, or N), > 0, in the units of
            (N m) (rad/s) s per pseudo-inertia unit; the step is c = h/gamma.
        step: "exponential" or "mirror".
        max_log_step: the largest |log| of an eigenvalue change in one step
            (see the module docstring), > 0.

    Raises:
        ValueError: a gain that is not positive (naming adaptation_gain), an
            unknown step.
    """

    def __init__(
        self,
        num_links: int,
        adaptation_gain,
        *,
        step: str = "exponential",
        max_log_step: float = 10.0,
    ):
        if isinstance(num_links, bool) or not isinstance(num_links, int | np.integer):
            raise ValueError(f"num_links must be an integer >= 1, got {num_links!r}")
        if num_links < 1:
            raise ValueError(f"num_links must be an integer >= 1, got {num_links!r}")
        self.num_links = n = int(num_links)
        self.gamma = _gains("adaptation_gain (gamma)", adaptation_gain, n)
        if step not in STEPS:
            raise ValueError(f"step must be one of {STEPS}, got {step!r}")
        self.step_kind = step
        self.max_log_step = float(
            _gains("max_log_step", max_log_step, 1)[0]
        )  # one positive number
        self._mirror = step == "mirror"
        self._inv_gamma = 1.0 / self.gamma
        self._c = np.empty(n)
        self._y = np.zeros((n, 10))
        self._B = np.zeros((n, 4, 4))
        self._work = np.zeros((8, 4, 4))
        #: [shortened steps, halvings / mirror fallbacks, held links] so far.
        self.status = np.zeros(3, dtype=np.int64)
        self._warm_up()

    def initial_state(self, phi) -> np.ndarray:
        """P (N, 4, 4) from 10 N standard parameters; ValueError naming the
        first link that is not physically consistent."""
        phi = np.asarray(phi, dtype=float).reshape(-1)
        if phi.shape != (10 * self.num_links,):
            raise ValueError(
                f"initial parameters must have {10 * self.num_links} entries, got "
                f"{phi.shape[0]}"
            )
        P = np.ascontiguousarray(pseudo_inertia(phi.reshape(self.num_links, 10)))
        ok = np.linalg.eigvalsh(P)[:, 0] > 0
        if not ok.all():
            i = int(np.argmin(ok))
            raise ValueError(
                f"initial parameters of link {i} are not physically consistent "
                "(pseudo-inertia not positive definite)"
            )
        return P

    def update(self, P, S, s, h: float) -> int:
        """One step in place: P (N, 4, 4) C-contiguous, S (n, 10 N) the
        Slotine-Li regressor, s (n,) the sliding error (rad/s), h (s) > 0.
        Returns the number of links held this step (0 normally)."""
        c = self._c
        for i in range(self.num_links):
            c[i] = h * self._inv_gamma[i]
        return natural_update_kernel(
            S, s, P, c, self.max_log_step, self._mirror, self._y, self._B,
            self._work, self.status,
        )  # fmt: skip

    def step_duals(self, P, B, h: float) -> int:
        """The step for given duals B (N, 4, 4), in place on P."""
        self._c[:] = h * self._inv_gamma
        return natural_step_kernel(
            P, np.ascontiguousarray(B, dtype=float), self._c, self.max_log_step,
            self._mirror, self._work, self.status,
        )  # fmt: skip

    @staticmethod
    def parameters(P) -> np.ndarray:
        """Phi_hat (10 N) from P (N, 4, 4)."""
        return phi_from_pseudo_inertia(P).reshape(-1)

    @staticmethod
    def min_eigenvalues(P) -> np.ndarray:
        """The smallest eigenvalue of each link's P (N,)."""
        return np.linalg.eigvalsh(np.asarray(P))[..., 0]

    def _warm_up(self) -> None:
        n = self.num_links
        P = np.zeros((n, 4, 4))
        P[:] = np.eye(4)
        self.update(P, np.zeros((1, 10 * n)), np.zeros(1), 1e-3)
        self.status[:] = 0


# ---- the whole-arm sampled controller ---------------------------------------------


def sliding_error(q, v, q_d, v_d, a_d, lambda_):
    """(qdot_r, qddot_r, s): qdot_r = qdot_d - lambda e_q, qddot_r = qddot_d
    - lambda (qdot - qdot_d), s = qdot - qdot_r (the kernel the other
    controllers use, drakeft.kernels.controllers.sliding_errors)."""
    args = [np.ascontiguousarray(x, dtype=float) for x in (q, v, q_d, v_d, a_d)]
    v_r, a_r, s = (np.empty(args[0].shape[0]) for _ in range(3))
    sliding_errors(*args, float(lambda_), v_r, a_r, s)
    return v_r, a_r, s


def sphere_guess(num_links: int, mass: float, radius: float) -> np.ndarray:
    """The default initial guess without a prior: every link a uniform solid
    sphere of ``mass`` (kg) and ``radius`` (m) centred on its body origin
    (phi = [m, 0, 0, 0, I, 0, 0, I, 0, I], I = 2 m r^2 / 5; P = diag(m r^2/5,
    m r^2/5, m r^2/5, m), positive definite for m, r > 0). 10 N entries."""
    m = float(_gains("initial_mass", mass, 1)[0])
    r = float(_gains("initial_radius", radius, 1)[0])
    inertia = 0.4 * m * r * r
    link = np.array([m, 0, 0, 0, inertia, 0, 0, inertia, 0, inertia], dtype=float)
    return np.tile(link, int(num_links))


class NaturalSlotineLi:
    r"""Slotine-Li control with the natural law, sampled at h: the whole-arm
    controller's numerics (no Drake; drakeft.systems.controllers.natural wraps
    it). At t_k, with the measured (q, qdot) and the reference,

        s_k = qdot - qdot_r,  S_k = S_r(q, qdot, qdot_r, qddot_r)  (N x 10 N),
        P_i,k+1 = the natural step of P_i,k with B_i = dual(S_k,i^T s_k), c = h/gamma,
        tau_k = S_k Phi(P_k+1) - K s_k

    (the order of the Slotine-Li block: adapt, then the torque with the new
    estimate). ``step`` works in place on P (N, 4, 4); every P_k+1 is positive
    definite (checked by its Cholesky factorization inside the step, see
    NaturalAdaptiveLaw), so every Phi_hat_k is physically consistent.

    Args:
        regressor: drakeft.dynamics.InertialRegressor (N joints, N links).
        K: damping (N m s/rad), one or N, > 0.
        lambda_: (1/s), > 0.
        adaptation_gain: gamma (> 0), one or N.
        time_step: h (s), > 0.
        initial_parameters: Phi_hat(0) (10 N standard parameters),
            physically consistent per link.
        step, max_log_step: as for NaturalAdaptiveLaw.
        joint_terms: a drakeft.online.natural_joint_terms.NaturalJointTerms
            (friction, armature), or None (inertial only). With it, ``step``
            takes theta_hat (F) too: adapted after P with the same s_k, and
            tau_k += Y_f(qdot_r, qddot_r) theta_hat_k+1.

    Raises:
        ValueError: one line naming the bad argument (a gamma that is not
            positive, an inconsistent initial guess, ...).
    """

    def __init__(
        self,
        regressor,
        *,
        K,
        lambda_,
        adaptation_gain,
        time_step,
        initial_parameters,
        step: str = "exponential",
        max_log_step: float = 10.0,
        joint_terms=None,
    ):
        self.regressor = regressor
        self.joint_terms = joint_terms
        self.num_joints = n = int(regressor.num_joints)
        self.law = NaturalAdaptiveLaw(
            n, adaptation_gain, step=step, max_log_step=max_log_step
        )
        self.initial_pseudo_inertias = self.law.initial_state(initial_parameters)
        self.K = _gains("K", K, n)
        self.lambda_ = float(_gains("lambda_", lambda_, 1)[0])
        self.time_step = float(_gains("time_step", time_step, 1)[0])
        self._S = np.zeros((n, 10 * n))
        self._phi = np.zeros((n, 10))
        #: Phi(P_k+1) (10 N) of the last step (a view, overwritten by the next).
        self.parameters = self._phi.reshape(-1)

    def step(self, q, v, q_d, v_d, a_d, P, theta=None):
        """One control period: updates P (N, 4, 4, C-contiguous) in place
        (and theta, the joint terms' estimate, when given); returns (tau_k,
        s_k, the number of links held this step) and leaves Phi(P_k+1) in
        ``parameters``."""
        v_r, a_r, s = sliding_error(q, v, q_d, v_d, a_d, self.lambda_)
        S = self.regressor.slotine_li_unchecked(
            np.ascontiguousarray(q, dtype=float),
            np.ascontiguousarray(v, dtype=float),
            v_r,
            a_r,
            self._S,
        )
        held = self.law.update(P, S, s, self.time_step)
        parameters_into(P, self._phi)
        tau = S @ self.parameters - self.K * s
        if theta is not None:
            jt = self.joint_terms
            jt.update(theta, v_r, a_r, s, self.time_step)
            tau = tau + jt.torque(theta, v_r, a_r)
        return tau, s, held
