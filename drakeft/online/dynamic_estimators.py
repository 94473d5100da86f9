r"""Online estimators of the dynamic (inertial) parameters: gradient, RLS, DREM,
composite and concurrent learning.

Layer: numerics (no pydrake). Each class implements the handbook's estimator
protocol, so the generic LeafSystem wrapper ``drakeft.systems.estimators.
EstimatorSystem`` runs any of them, and the benchmark swaps them by name
(``drakeft.online.registry.ESTIMATORS``).

Measurement model (all of them): y = S Phi (+ noise), S (N x P), y (N,). For the
paper's acceleration form S = S_r(q, qdot, qddot) in base coordinates (eq. 13-16)
and y = tau (N m); for the filtered form S = S_f, y = tau_f. Phi_hat is in the
units of the regressor's parameters (kg, kg m, kg m^2 and their base combinations).

Protocol (handbook, "Online estimators")::

    num_parameters, num_outputs, state_size
    initial_state() -> (state_size,)
    step(state, h, S, y) -> bool          # in place; False = sample rejected
    estimate(state) -> (P,) view;  excitation(state) -> float;  rejected(state) -> int
    update(h, S, y) -> (P,)               # on an internal state

State layout, common to the five classes: ``state[:P]`` is Phi_hat,
``state[P]`` the number of rejected samples, ``state[P + 1]`` a law-specific
scalar (documented per class), then the law's own memory.

A sample is rejected (the estimate and every memory are left unchanged, the
count goes up) when h is not finite and > 0, when S or y has a non-finite entry,
or when the law's small linear system is not numerically positive definite.
A shape mismatch of S or y is a programming error: ValueError.

Every update is one numba kernel working in preallocated workspaces (no
allocation per step, except the concurrent-learning stack selection, which runs
at most once per ``record_interval``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from drakeft.kernels.linalg import (
    accumulate_information,
    all_finite,
    cholesky,
    cholesky_solve,
    min_eigenvalue,
)

__all__ = [
    "CompositeEstimator",
    "ConcurrentLearningEstimator",
    "DremEstimator",
    "GradientEstimator",
    "RlsEstimator",
]


def _positive(name: str, value, *, allow_zero: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.floating):
        raise ValueError(f"{name} must be a number, got {value!r}")
    value = float(value)
    ok = value >= 0.0 if allow_zero else value > 0.0
    if not (math.isfinite(value) and ok):
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} must be finite and {bound}, got {value!r}")
    return value


class _OnlineEstimator:
    """Shared protocol plumbing (sizes, checks, the internal state of ``update``)."""

    _extra: int = 0  # state entries after [Phi_hat; rejected; scalar]

    def __init__(self, num_parameters: int, num_outputs: int, initial_estimate=None):
        for name, value in (
            ("num_parameters", num_parameters),
            ("num_outputs", num_outputs),
        ):
            if isinstance(value, bool) or not isinstance(value, int | np.integer):
                raise ValueError(f"{name} must be an int, got {value!r}")
            if value < 1:
                raise ValueError(f"{name} must be >= 1, got {value}")
        self.num_parameters = int(num_parameters)
        self.num_outputs = int(num_outputs)
        p = self.num_parameters
        if initial_estimate is None:
            theta0 = np.zeros(p)
        else:
            theta0 = np.asarray(initial_estimate, dtype=float)
            if theta0.shape != (p,) or not np.all(np.isfinite(theta0)):
                raise ValueError(
                    f"initial_estimate must be finite with shape ({p},), got "
                    f"shape {theta0.shape}"
                )
        self._theta0 = theta0.copy()
        self._internal: np.ndarray | None = None

    @property
    def state_size(self) -> int:
        return self.num_parameters + 2 + self._extra

    def initial_state(self) -> np.ndarray:
        x = np.zeros(self.state_size)
        x[: self.num_parameters] = self._theta0
        self._init_memory(x)
        return x

    def _init_memory(self, x: np.ndarray) -> None:
        pass

    def _inputs(self, state, S, y):
        """Returns (state, S, y) as the kernels need them, or raises ValueError.
        Fast path when they already are C-contiguous float64 of the right shape."""
        n, p = self.num_outputs, self.num_parameters
        if not (
            type(S) is np.ndarray and S.dtype == np.float64 and S.flags.c_contiguous
        ):
            S = np.ascontiguousarray(S, dtype=float)
        if not (
            type(y) is np.ndarray and y.dtype == np.float64 and y.flags.c_contiguous
        ):
            y = np.ascontiguousarray(y, dtype=float)
        if S.shape != (n, p):
            raise ValueError(f"S must have shape ({n}, {p}), got {S.shape}")
        if y.shape != (n,):
            raise ValueError(f"y must have shape ({n},), got {y.shape}")
        if (
            type(state) is not np.ndarray
            or state.dtype != np.float64
            or state.shape != (self.state_size,)
            or not state.flags.c_contiguous
        ):
            raise ValueError(
                f"state must be a C-contiguous float64 array of shape "
                f"({self.state_size},)"
            )
        return state, S, y

    def estimate(self, state) -> np.ndarray:
        """Phi_hat (P,), a view into ``state``."""
        return state[: self.num_parameters]

    def rejected(self, state) -> int:
        """Number of rejected samples so far."""
        return int(state[self.num_parameters])

    def update(self, h: float, S, y) -> np.ndarray:
        """step() on an internal state (created on first use); returns a copy of
        Phi_hat. For hardware callbacks that keep no state of their own."""
        if self._internal is None:
            self._internal = self.initial_state()
        self.step(self._internal, h, S, y)
        return self.estimate(self._internal).copy()

    def reset(self) -> None:
        """Forgets the internal state of ``update``."""
        self._internal = None


# ---------------------------------------------------------------------------
# gradient


@njit(cache=True)
def _gradient_step(state, h, S, y, gain, mu, A, L, r, u):  # pragma: no cover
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


class GradientEstimator(_OnlineEstimator):
    r"""Normalized gradient law, discretized by backward Euler.

        Phi_hat_dot = Gamma S^T (y - S Phi_hat) / m^2,   m^2 = 1 + mu ||S||_F^2,

    the (Gamma-scaled) steepest descent of ||y - S Phi_hat||^2 / (2 m^2), with
    Gamma = gamma I or a diagonal diag(gamma_k). One step of length h:

        Phi_hat+ = Phi_hat + c Gamma S^T (I_N + c S Gamma S^T)^-1 (y - S Phi_hat),
        c = h / m^2,

    i.e. (I + c Gamma S^T S) Phi_hat+ = Phi_hat + c Gamma S^T y (Woodbury: an
    N x N solve). Unconditionally stable (the explicit step needs
    c lambda_max(Gamma S^T S) < 2).

    Speed: while h lambda_max(Gamma S^T S) / m^2 << 1 (the averaging regime) the
    error decays like exp(-lambda_min(Gamma mean(S^T S / m^2)) t); past it the
    step becomes a projection on the current N rows and barely moves the weak
    directions. On Baxter's base regressor along diagrams/dynamic_excitation.yaml
    mean(S^T S) has eigenvalues 0.38 to 413 and ||S||_F^2 reaches 5.3e3, so a
    scalar gain converges at <= ~0.04/s; the Jacobi-scaled gain
    gamma_k = gamma / mean(S^T S)_kk (cond 109 instead of 1086) at ~0.2/s for
    gamma = 5. The gradient law is a slow baseline on 43 parameters.

    ``state[P + 1]``: ||S||_F^2 of the last accepted sample (``excitation``:
    the gradient law keeps no information matrix).

    Args:
        num_parameters: P. num_outputs: N.
        gain: gamma (1/s per unit of S^T S / m^2): a number, or (P,) entries
            of a diagonal Gamma; > 0.
        normalization: mu (1 / units of ||S||^2), >= 0; 0 = unnormalized.
        initial_estimate: Phi_hat(0) (P,), default 0.
    """

    def __init__(
        self,
        num_parameters: int,
        num_outputs: int,
        *,
        gain: float = 1.0,
        normalization: float = 0.0,
        initial_estimate=None,
    ):
        super().__init__(num_parameters, num_outputs, initial_estimate)
        p, n = self.num_parameters, self.num_outputs
        if np.ndim(gain) == 0:
            self._gain = np.full(p, _positive("gain", gain))
        else:
            g = np.asarray(gain, dtype=float)
            if g.shape != (p,) or not np.all(np.isfinite(g) & (g > 0)):
                raise ValueError(
                    f"gain must be a number or ({p},) finite entries > 0, got {gain!r}"
                )
            self._gain = g.copy()
        self.normalization = _positive("normalization", normalization, allow_zero=True)
        self._consts = np.array([self.normalization])
        self._work = (np.zeros((n, n)), np.zeros((n, n)), np.zeros(n), np.zeros(n))

    @property
    def gain(self) -> np.ndarray:
        """The diagonal of Gamma (P,)."""
        return self._gain.copy()

    def step(self, state, h: float, S, y) -> bool:
        state, S, y = self._inputs(state, S, y)
        return _gradient_step(
            state, float(h), S, y, self._gain, self._consts[0], *self._work
        )

    def excitation(self, state) -> float:
        """||S||_F^2 of the last accepted sample."""
        return float(state[self.num_parameters + 1])


# ---------------------------------------------------------------------------
# covariance-form updates shared by RLS and composite


@njit(cache=True)
def _times(S, Pm, G):  # pragma: no cover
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
def _covariance_update(Pm, S, lam, weight, G, A, L, X):  # pragma: no cover
    """In place: Pm <- (Pm - Pm S^T (lam/weight I + S Pm S^T)^-1 S Pm) / lam, i.e.
    Pm^-1 <- lam Pm^-1 + weight S^T S (symmetrized). G = S Pm and A = its
    N x N system, L its factor, X = A^-1 G are left in the workspaces.
    Returns False (Pm untouched) if A is not positive definite."""
    n, p = S.shape
    _times(S, Pm, G)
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
def _bound_trace(Pm, max_trace):  # pragma: no cover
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
def _rls_step(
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
    if not _covariance_update(Pm, S, lam, 1.0, G, A, L, X):
        state[p] += 1.0
        return False
    cholesky_solve(L, r, u)
    for k in range(p):
        s = 0.0
        for i in range(n):
            s += G[i, k] * u[i]
        state[k] += s
    state[p + 1] = _bound_trace(Pm, max_trace)
    return True


class RlsEstimator(_OnlineEstimator):
    r"""Recursive least squares with exponential forgetting and a bounded trace.

    Minimizes sum_j lam^(k - j) ||y_j - S_j Phi||^2 (+ the forgotten prior) with
    lam = e^{-delta h} per sample. Covariance form, one N x N solve per step:

        A = lam I_N + S P S^T,    e = y - S Phi_hat,
        Phi_hat+ = Phi_hat + P S^T A^-1 e,
        P+ = (P - P S^T A^-1 S P) / lam        (P+^-1 = lam P^-1 + S^T S),

    then, if trace(P+) > c_max, P+ <- c_max P+ / trace(P+) (bounded trace: in
    directions the data stop exciting, forgetting would let P grow without bound,
    "wind-up"; a uniform rescale of P is a uniform rescale of all the weights, so
    it changes the gain, not the minimizer).

    ``state[P + 1]``: trace(P) before the bound. ``excitation``:
    lambda_min(P^-1) = 1 / lambda_max(P), the information in the worst direction.

    Args:
        num_parameters: P. num_outputs: N.
        forgetting: delta (1/s), >= 0: memory e^{-delta t}; 0 = none.
        initial_covariance: p0 of P(0) = p0 I (units of Phi^2 per unit y^2), > 0.
        max_trace: c_max, >= P p0 (default 10 P p0).
        initial_estimate: Phi_hat(0) (P,), default 0.
    """

    def __init__(
        self,
        num_parameters: int,
        num_outputs: int,
        *,
        forgetting: float = 0.5,
        initial_covariance: float = 1e3,
        max_trace: float | None = None,
        initial_estimate=None,
    ):
        super().__init__(num_parameters, num_outputs, initial_estimate)
        p, n = self.num_parameters, self.num_outputs
        self._extra = p * p
        self.forgetting = _positive("forgetting", forgetting, allow_zero=True)
        self.initial_covariance = _positive("initial_covariance", initial_covariance)
        if max_trace is None:
            max_trace = 10.0 * p * self.initial_covariance
        self.max_trace = _positive("max_trace", max_trace)
        if self.max_trace < p * self.initial_covariance:
            raise ValueError(
                f"max_trace ({self.max_trace}) must be >= P * initial_covariance "
                f"({p * self.initial_covariance})"
            )
        self._consts = np.array([self.forgetting, self.max_trace])
        self._work = (
            np.zeros((n, p)),
            np.zeros((n, n)),
            np.zeros((n, n)),
            np.zeros((n, p)),
            np.zeros(n),
            np.zeros(n),
        )

    def _init_memory(self, x):
        p = self.num_parameters
        x[p + 1] = p * self.initial_covariance
        x[p + 2 :].reshape(p, p)[:] = self.initial_covariance * np.eye(p)

    def covariance(self, state) -> np.ndarray:
        """P (P x P), a view into ``state``."""
        p = self.num_parameters
        return state[p + 2 :].reshape(p, p)

    def step(self, state, h: float, S, y) -> bool:
        state, S, y = self._inputs(state, S, y)
        c = self._consts
        return _rls_step(state, float(h), S, y, c[0], c[1], *self._work)

    def excitation(self, state) -> float:
        """1 / lambda_max(P) (units of the information S^T S)."""
        return float(1.0 / np.linalg.eigvalsh(self.covariance(state))[-1])


# ---------------------------------------------------------------------------
# composite adaptation (Slotine and Li 1989), estimator part


@njit(cache=True)
def _composite_step(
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
    if not _covariance_update(Pm, S, a, h, G, A, L, X):
        state[p] += 1.0
        return False
    # Prediction-error term, backward Euler with Gamma+:
    # Phi+ = Phi + h Gamma+ W^T (I + h W Gamma+ W^T)^-1 (y - W Phi).
    _times(S, Pm, G)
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


class CompositeEstimator(_OnlineEstimator):
    r"""The estimator part of Slotine and Li's composite adaptive controller
    (Slotine and Li 1989, "Composite adaptive control of robot manipulators",
    Automatica 25(4)), with their bounded-gain-forgetting (BGF) gain.

    The composite law drives Phi_hat by the tracking error *and* the
    torque-prediction error e = W Phi_hat - y (W: the filtered regressor, y the
    filtered torque):

        Phi_hat_dot = -Gamma(t) (Y_r^T s + W^T e),                     (1)
        d/dt Gamma^-1 = -lambda(t) Gamma^-1 + W^T W,
        lambda(t) = lambda_0 (1 - trace(Gamma) / k_0).

    The controller contributes the tracking term Y_r^T s (Y_r = S_r(q, qdot,
    qdot_r, qddot_r), s = qdot - qdot_r, eq. 25-27 of the paper) and uses Phi_hat
    in tau = Y_r Phi_hat - K_D s; pass it as ``drive`` to :meth:`step_composite`.
    This class holds Phi_hat and Gamma and applies the prediction-error term; its
    :meth:`step` is (1) without the tracking term (pure identification, as in the
    benchmark under an inverse-dynamics controller). BGF keeps trace(Gamma) <= k_0
    (lambda = 0 once the trace reaches k_0, then Gamma only shrinks) and forgets
    with rate lambda_0 while the data keep Gamma small.

    Discretization over a step h (Gamma+ and Phi_hat+ in that order):

        Gamma+^-1 = e^{-lambda h} Gamma^-1 + h W^T W                (Woodbury)
        Phi_hat+ = Phi_hat + h Gamma+ W^T (I + h W Gamma+ W^T)^-1 (y - W Phi_hat)
                   - h Gamma+ drive,

    backward Euler on the prediction-error term (stable for any Gamma), forward
    Euler on the tracking term. Gamma is a continuous-time gain: it does not
    depend on the sample rate (h weights each sample).

    ``state[P + 1]``: lambda(t) used by the last step. ``excitation``:
    1 / lambda_max(Gamma).

    Args:
        num_parameters: P. num_outputs: N.
        forgetting: lambda_0 (1/s), >= 0.
        initial_gain: gamma_0 of Gamma(0) = gamma_0 I, > 0.
        max_trace: k_0 > P gamma_0 (default 10 P gamma_0).
        initial_estimate: Phi_hat(0) (P,), default 0.
    """

    def __init__(
        self,
        num_parameters: int,
        num_outputs: int,
        *,
        forgetting: float = 0.5,
        initial_gain: float = 1e3,
        max_trace: float | None = None,
        initial_estimate=None,
    ):
        super().__init__(num_parameters, num_outputs, initial_estimate)
        p, n = self.num_parameters, self.num_outputs
        self._extra = p * p
        self.forgetting = _positive("forgetting", forgetting, allow_zero=True)
        self.initial_gain = _positive("initial_gain", initial_gain)
        if max_trace is None:
            max_trace = 10.0 * p * self.initial_gain
        self.max_trace = _positive("max_trace", max_trace)
        if self.max_trace <= p * self.initial_gain:
            raise ValueError(
                f"max_trace ({self.max_trace}) must be > P * initial_gain "
                f"({p * self.initial_gain})"
            )
        self._consts = np.array([self.forgetting, self.max_trace])
        self._no_drive = np.zeros(p)
        self._work = (
            np.zeros((n, p)),
            np.zeros((n, n)),
            np.zeros((n, n)),
            np.zeros((n, p)),
            np.zeros(n),
            np.zeros(n),
        )

    def _init_memory(self, x):
        p = self.num_parameters
        x[p + 2 :].reshape(p, p)[:] = self.initial_gain * np.eye(p)

    def gain_matrix(self, state) -> np.ndarray:
        """Gamma (P x P), a view into ``state``."""
        p = self.num_parameters
        return state[p + 2 :].reshape(p, p)

    def step(self, state, h: float, S, y) -> bool:
        state, S, y = self._inputs(state, S, y)
        c = self._consts
        return _composite_step(
            state, float(h), S, y, self._no_drive, False, c[0], c[1], *self._work
        )

    def step_composite(self, state, h: float, S, y, drive) -> bool:
        """step() plus the controller's tracking term: ``drive`` = Y_r^T s (P,)."""
        state, S, y = self._inputs(state, S, y)
        drive = np.ascontiguousarray(drive, dtype=float)
        if drive.shape != (self.num_parameters,):
            raise ValueError(
                f"drive must have shape ({self.num_parameters},), got {drive.shape}"
            )
        c = self._consts
        return _composite_step(
            state, float(h), S, y, drive, True, c[0], c[1], *self._work
        )

    def excitation(self, state) -> float:
        """1 / lambda_max(Gamma)."""
        return float(1.0 / np.linalg.eigvalsh(self.gain_matrix(state))[-1])


# ---------------------------------------------------------------------------
# DREM


@njit(cache=True)
def _drem_step(state, h, S, y, rate, gain, rcond_min, L, x):  # pragma: no cover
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


class DremEstimator(_OnlineEstimator):
    r"""Dynamic regressor extension and mixing (Aranovskiy, Bobtsov, Ortega and
    Pyrkin, "Performance enhancement of parameter estimators via dynamic
    regressor extension and mixing", IEEE TAC 62(7), 2017), with a
    Kreisselmeier extension and a scale-free determinant.

    Extension (a stable LTI filter of y = S Phi, the "K-filter", rate a):

        Phi_e_dot = -a Phi_e + S^T S,   Y_e_dot = -a Y_e + S^T y,   Y_e = Phi_e Phi,

    a P x P extended regressor (sampled exactly as the information of eq. 13).
    Mixing: multiplying by adj(Phi_e) gives P scalar regressions
    det(Phi_e) Phi_i = (adj(Phi_e) Y_e)_i, and each Phi_hat_i follows its own
    scalar gradient law, so the parameters converge element-wise monotonically.

    Why not det(Phi_e) as is: for P = 43 it is the product of 43 eigenvalues
    that carry the parameters' units (kg^2 to kg^2 m^4). Measured on Baxter's
    base regressor along diagrams/dynamic_excitation.yaml (1 kHz, a = 1/s): the
    eigenvalues of Phi_e span 2.5e-6 to 393 after 1 s and 0.23 to 403 from 5 s on,
    and log10 det(Phi_e) goes from -25.6 (1 s) to +28.5 (2 s) to +45.6 (5-10 s).
    The DREM rate gamma det^2 thus moves over 140 decades within 4 s: first no
    adaptation at all (1e-51), then an instantaneous jump (1e91 h >> 1); det^2
    scales as (size of S)^172, so it overflows float64 (> 1e308) if S grows 18x
    (a faster trajectory, a heavier arm), and expressing masses in grams instead
    of kg divides det by 1e6 per column so changed. No gain gamma is right for
    long. Any positive scalar c(t)
    may divide both sides of the mixed equation, so this class uses

        Delta = (det Phi_e / prod_j (Phi_e)_jj)^(1/P)  in [0, 1]   (Hadamard),

    det of the unit-diagonal (Jacobi-scaled) Phi_e, to the power 1/P: it is 0
    exactly when Phi_e is singular (the DREM identifiability condition is kept),
    invariant to the parameters' units and to the filter's overall decay, and
    well inside float64 (computed as a sum of logs of the Cholesky diagonal):
    on the same data Delta = 0.033 (1 s), 0.15 (2 s), 0.43 (5 s on).
    The mixed regression is Delta Phi_i = (c^-1 adj(Phi_e) Y_e)_i = Delta
    (Phi_e^-1 Y_e)_i with c = det(Phi_e) / Delta; adj is never formed (one
    Cholesky solve). The scalar laws Phi_hat_i_dot = -gamma Delta (Delta
    Phi_hat_i - Y_i) are integrated exactly over h with Delta held:

        Phi_hat_i+ = x_i + (Phi_hat_i - x_i) e^{-gamma Delta^2 h},  x = Phi_e^-1 Y_e.

    While Phi_e is numerically singular (Cholesky diagonal ratio^2 < rcond_min)
    Delta = 0 and Phi_hat is held.

    ``state[P + 1]`` and ``excitation``: Delta of the last step.

    Args:
        num_parameters: P. num_outputs: N.
        forgetting: a (1/s), > 0, the extension filter's rate.
        gain: gamma (1/s), > 0.
        min_reciprocal_condition: hold threshold, in (0, 1).
        initial_estimate: Phi_hat(0) (P,), default 0.
    """

    def __init__(
        self,
        num_parameters: int,
        num_outputs: int,
        *,
        forgetting: float = 1.0,
        gain: float = 100.0,
        min_reciprocal_condition: float = 1e-14,
        initial_estimate=None,
    ):
        super().__init__(num_parameters, num_outputs, initial_estimate)
        p = self.num_parameters
        self._extra = p * p + p
        self.forgetting = _positive("forgetting", forgetting)
        self.gain = _positive("gain", gain)
        self.min_reciprocal_condition = _positive(
            "min_reciprocal_condition", min_reciprocal_condition
        )
        if self.min_reciprocal_condition >= 1.0:
            raise ValueError(
                f"min_reciprocal_condition must be < 1, got "
                f"{self.min_reciprocal_condition}"
            )
        self._consts = np.array(
            [self.forgetting, self.gain, self.min_reciprocal_condition]
        )
        self._work = (np.zeros((p, p)), np.zeros(p))

    def extended_regressor(self, state) -> np.ndarray:
        """Phi_e (P x P), a view into ``state``."""
        p = self.num_parameters
        return state[p + 2 : p + 2 + p * p].reshape(p, p)

    def extended_measurement(self, state) -> np.ndarray:
        """Y_e (P,), a view into ``state``."""
        p = self.num_parameters
        return state[p + 2 + p * p :]

    def step(self, state, h: float, S, y) -> bool:
        state, S, y = self._inputs(state, S, y)
        c = self._consts
        return _drem_step(state, float(h), S, y, c[0], c[1], c[2], *self._work)

    def excitation(self, state) -> float:
        """Delta in [0, 1] (see the class docstring)."""
        return float(state[self.num_parameters + 1])


# ---------------------------------------------------------------------------
# concurrent learning


@njit(cache=True)
def _stack_information(stack_S, filled, Om):  # pragma: no cover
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
def _concurrent_step(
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
                _stack_information(stack_S, filled, Om)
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


class ConcurrentLearningEstimator(_OnlineEstimator):
    r"""Concurrent learning with a history stack (Chowdhary and Johnson,
    "Concurrent learning for convergence in adaptive control without persistency
    of excitation", CDC 2010; "A singular value maximizing data recording
    algorithm for concurrent learning", ACC 2011).

    The gradient law on the current sample plus a stack of M recorded samples
    (S_j, y_j):

        Phi_hat_dot = -Gamma [ S^T (S Phi_hat - y) / m^2
                               + sum_j S_j^T (S_j Phi_hat - y_j) ]
                    = -Gamma [ S^T (S Phi_hat - y) / m^2 + Omega Phi_hat - Xi ],

    Omega = sum_j S_j^T S_j, Xi = sum_j S_j^T y_j. Once Omega > 0 (the rank
    condition: M N >= P rows spanning the parameters) the error decays at least
    as e^{-Gamma lambda_min(Omega) t}, with no persistent excitation needed
    afterwards. Backward Euler over h (stable for any Gamma; one P x P Cholesky):

        (I + h Gamma (S^T S / m^2 + Omega)) Phi_hat+ = Phi_hat
                                                     + h Gamma (S^T y / m^2 + Xi).

    Recording, at most every ``record_interval`` s and only if the sample is new
    (||S - S_last||_F^2 >= novelty ||S||_F^2): while the stack is not full, append;
    then try the sample in place of each recorded one and keep the swap that
    maximizes lambda_min(Omega) (the singular-value-maximizing rule), if it
    increases it. Omega and Xi are recomputed from the stack at each swap (no
    drift). That costs M symmetric eigenproblems of size P per recording attempt,
    amortized over the interval.

    ``state[P + 1]`` and ``excitation``: lambda_min(Omega).

    Args:
        num_parameters: P. num_outputs: N.
        gain: Gamma (1/s per unit of S^T S), > 0.
        normalization: mu of m^2 = 1 + mu ||S||_F^2 on the current sample, >= 0.
        stack_size: M samples (each N rows), >= 1.
        record_interval: minimum time between recordings (s), >= 0.
        novelty: threshold of the relative change of S, >= 0.
        initial_estimate: Phi_hat(0) (P,), default 0.
    """

    def __init__(
        self,
        num_parameters: int,
        num_outputs: int,
        *,
        gain: float = 1.0,
        normalization: float = 0.0,
        stack_size: int = 20,
        record_interval: float = 0.05,
        novelty: float = 0.05,
        initial_estimate=None,
    ):
        super().__init__(num_parameters, num_outputs, initial_estimate)
        p, n = self.num_parameters, self.num_outputs
        if isinstance(stack_size, bool) or not isinstance(stack_size, int | np.integer):
            raise ValueError(f"stack_size must be an int, got {stack_size!r}")
        if stack_size < 1:
            raise ValueError(f"stack_size must be >= 1, got {stack_size}")
        self.stack_size = int(stack_size)
        self.gain = _positive("gain", gain)
        self.normalization = _positive("normalization", normalization, allow_zero=True)
        self.record_interval = _positive(
            "record_interval", record_interval, allow_zero=True
        )
        self.novelty = _positive("novelty", novelty, allow_zero=True)
        m = self.stack_size
        self._extra = 2 + p * p + p + n * p + m * n * p + m * n + p
        self._consts = np.array(
            [self.gain, self.normalization, self.record_interval, self.novelty]
        )
        self._work = (
            np.zeros((p, p)),
            np.zeros((p, p)),
            np.zeros(p),
            np.zeros((p, p)),
            np.zeros(p),
            np.zeros(p),
        )

    def _init_memory(self, x):
        # time since the last recording starts "long ago": the first sample is recorded
        x[self.num_parameters + 3] = 1e30
        x[-self.num_parameters :] = 1.0  # eigenvector warm start

    def stack_information(self, state) -> np.ndarray:
        """Omega = sum_j S_j^T S_j (P x P), a view into ``state``."""
        p = self.num_parameters
        return state[p + 4 : p + 4 + p * p].reshape(p, p)

    def num_recorded(self, state) -> int:
        return int(state[self.num_parameters + 2])

    def step(self, state, h: float, S, y) -> bool:
        state, S, y = self._inputs(state, S, y)
        c = self._consts
        return _concurrent_step(
            state, float(h), S, y, self.stack_size, c[0], c[1], c[2], c[3], *self._work
        )

    def excitation(self, state) -> float:
        """lambda_min(Omega) of the history stack."""
        return float(state[self.num_parameters + 1])
