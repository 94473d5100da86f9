"""The finite-time dynamic-parameter estimator of Section III-B as a Drake-free class.

Layer: numerics (no pydrake). Measurement model y = S Phi (+ noise) with S (N x P)
and y (N,): S = S_r(q, qdot, qddot) and y = tau for the paper's acceleration form,
S = S_f and y = tau_f for the filtered (acceleration-free) form (see
drakeft.dynamics.MomentumFilter). drakeft.systems.estimators.EstimatorSystem
wraps any estimator of this protocol in a LeafSystem; the fused paper block
drakeft.systems.dynamic_estimator.DynamicFiniteTimeEstimator runs the same kernels
(its compiled _estimator_sample calls ft_update; drakeft._kernel_cache keys numba's
cache by every kernel source, so an edit here recompiles it).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from drakeft.kernels.linalg import accumulate_information, cholesky, cholesky_solve

__all__ = ["FiniteTimeEstimator", "ft_update", "information_step"]


@numba.njit(cache=True)
def _information_step(U, B, S, tau, decay, h, shift, L, out):  # pragma: no cover
    """In place: U <- decay U + h S^T S, B <- decay B + h S^T tau; then
    out = (U + shift I)^-1 B by Cholesky (L is workspace). Returns
    (min diag L / max diag L)^2, or -1 if U + shift I is not positive definite."""
    accumulate_information(U, B, S, tau, decay, h)
    rcond = cholesky(U, L, shift)
    if rcond < 0.0:
        return rcond
    cholesky_solve(L, B, out)
    return rcond


@numba.njit(cache=True)
def _estimator_update(info, S, tau, decay_step, h, eta, p, L, qb):  # pragma: no cover
    """One update of the state vector info = [vec(U); B; held; decay] in place;
    writes Q B_c into ``qb`` if the solve succeeds. Returns the diagonal ratio of
    the Cholesky factor (-1: not PD, -2: non-finite data)."""
    n = S.shape[0]
    finite = True
    for i in range(n):
        if not math.isfinite(tau[i]):
            finite = False
        for j in range(p):
            if not math.isfinite(S[i, j]):
                finite = False
    m = p * p + p
    decay = info[m + 1] * decay_step
    U = info[: p * p].reshape((p, p))
    B = info[p * p : m]
    held = info[m]
    if finite:
        rcond = _information_step(U, B, S, tau, decay_step, h, decay * eta, L, qb)
    else:
        for k in range(m):
            info[k] *= decay_step
        rcond = -2.0
        held += 1.0
    if rcond < 0.0 and finite:
        held += 1.0
    info[m] = held
    info[m + 1] = decay
    return rcond


@numba.njit(cache=True)
def ft_update(
    info, S, y, decay_step, h, eta, rcond_min, L, solution, estimate
):  # pragma: no cover
    """One sample of the FT estimator, in place: (13) on info = [vec(U) (row-major);
    B; held count; e^{-delta t}], then the solve of (18)-(19) into the workspace
    ``solution`` (P,), copied into ``estimate`` (P,) if it is finite and its
    Cholesky diagonal ratio squared is >= rcond_min; otherwise the estimate is held
    and the sample counted in info's held entry. decay_step = e^{-delta h},
    eta of Q0 = eta I, L (P, P) workspace.

    Returns True if the estimate was updated. The kernel of both
    FiniteTimeEstimator and drakeft.systems.dynamic_estimator's fused block."""
    p = solution.shape[0]
    rcond = _estimator_update(info, S, y, decay_step, h, eta, p, L, solution)
    finite = True
    for j in range(p):
        finite = finite and math.isfinite(solution[j])
    if rcond >= rcond_min and finite:
        for j in range(p):
            estimate[j] = solution[j]
        return True
    if rcond >= 0.0:
        info[p * p + p] += 1.0  # ill-conditioned: keep the previous estimate, count it
    return False


@numba.njit(cache=True)
def _ft_step(
    state, S, y, decay_step, h, eta, rcond_min, L, solution
):  # pragma: no cover
    """FiniteTimeEstimator.step on state = [vec(U); B; held; decay; estimate].

    Returns True if the estimate was updated."""
    m = solution.shape[0] * (solution.shape[0] + 1)
    return ft_update(
        state[: m + 2], S, y, decay_step, h, eta, rcond_min, L, solution, state[m + 2 :]
    )


def information_step(U, B, S, tau, decay: float, h: float, shift: float):
    """One step of (13) and the solve of (18)-(19), as plain numpy (for tests).

    Returns (U_new, B_new, x, rcond) with U_new = decay U + h S^T S,
    B_new = decay B + h S^T tau and x = (U_new + shift I)^-1 B_new (NaN and
    rcond = -1 if U_new + shift I is not positive definite).
    """
    U = np.array(U, dtype=float, order="C", copy=True)
    B = np.array(B, dtype=float, copy=True)
    S = np.ascontiguousarray(S, dtype=float)
    tau = np.ascontiguousarray(tau, dtype=float)
    L = np.zeros_like(U)
    x = np.zeros_like(B)
    rcond = _information_step(U, B, S, tau, float(decay), float(h), float(shift), L, x)
    if rcond < 0:
        x[:] = np.nan
    return U, B, x, rcond


def _positive(name: str, value) -> float:
    if not (
        isinstance(value, int | float)
        and not isinstance(value, bool)
        and math.isfinite(value)
        and value > 0
    ):
        raise ValueError(f"{name} must be finite and > 0, got {value!r}")
    return float(value)


class FiniteTimeEstimator:
    r"""The FT estimator of eqs. (13), (17)-(23) on samples y_k = S_k Phi.

    Every sample (h_k the time since the previous one) updates

        U_k = e^{-delta h_k} U_k-1 + h_k S_k^T S_k,       (13)
        B_k = e^{-delta h_k} B_k-1 + h_k S_k^T y_k,

    the rectangle rule of U = int e^{-delta (t - r)} S^T S dr, B = int
    e^{-delta (t - r)} S^T y dr, so B = U Phi holds at every step for exact data.
    Q is never integrated from the Riccati equation (17); its closed form
    (18)-(19) is used: P_k = e^{-delta t_k} Q0 + U_k with Q0 = eta I is factored by
    Cholesky and the estimate is Q B = P^-1 B (eq. 23: -> Phi as
    e^{-delta t} eta / lambda_min(U) -> 0).

    A sample with a non-finite entry is skipped (U and B only decay), and a solve
    whose Cholesky diagonal ratio squared is below ``min_reciprocal_condition``
    (or fails) keeps the previous estimate; both are counted in ``rejected`` and
    make ``step`` return False. The estimate never becomes NaN.

    State vector (``state_size`` = P^2 + 2P + 2):
    [vec(U) (row-major); B; rejected count; e^{-delta t}; estimate].

    With a constant h this is bitwise the update of
    drakeft.systems.dynamic_estimator.DynamicFiniteTimeEstimator.

    Args:
        num_parameters: P.
        num_outputs: N (rows of S).
        forgetting: delta (1/s), > 0.
        initial_information: eta of Q0 = eta I (units of U), > 0.
        min_reciprocal_condition: hold threshold, > 0.
    """

    def __init__(
        self,
        num_parameters: int,
        num_outputs: int,
        *,
        forgetting: float = 2.0,
        initial_information: float = 1.0,
        min_reciprocal_condition: float = 1e-15,
    ):
        for name, value in (
            ("num_parameters", num_parameters),
            ("num_outputs", num_outputs),
        ):
            if (
                isinstance(value, bool)
                or not isinstance(value, int | np.integer)
                or value < 1
            ):
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
        self.num_parameters = int(num_parameters)
        self.num_outputs = int(num_outputs)
        self.forgetting = _positive("forgetting", forgetting)
        self.initial_information = _positive("initial_information", initial_information)
        self.min_reciprocal_condition = _positive(
            "min_reciprocal_condition", min_reciprocal_condition
        )
        p = self.num_parameters
        self.state_size = p * p + 2 * p + 2
        self._m = p * p + p
        self._L = np.zeros((p, p))
        self._solution = np.zeros(p)
        self._h_cached = None
        self._decay_cached = 1.0
        self._state = self.initial_state()

    def initial_state(self) -> np.ndarray:
        state = np.zeros(self.state_size)
        state[self._m + 1] = 1.0
        return state

    def _decay(self, h: float) -> float:
        if h != self._h_cached:
            if not (math.isfinite(h) and h > 0.0):
                raise ValueError(f"h must be finite and > 0, got {h!r}")
            self._h_cached = h
            self._decay_cached = math.exp(-self.forgetting * h)
        return self._decay_cached

    def step(self, state: np.ndarray, h: float, S: np.ndarray, y: np.ndarray) -> bool:
        """One sample, in place on ``state``; False if the estimate was held.

        S must be a C-contiguous float64 (N, P) array and y (N,) (not checked
        beyond what numba's typing does: this is the per-sample path)."""
        return _ft_step(
            state,
            S,
            y,
            self._decay(h),
            h,
            self.initial_information,
            self.min_reciprocal_condition,
            self._L,
            self._solution,
        )

    def estimate(self, state: np.ndarray) -> np.ndarray:
        """Q B (P,), a view of ``state``."""
        return state[self._m + 2 :]

    def information_matrix(self, state: np.ndarray) -> np.ndarray:
        """U (P x P), a view of ``state``."""
        p = self.num_parameters
        return state[: p * p].reshape(p, p)

    def information_vector(self, state: np.ndarray) -> np.ndarray:
        """B (P,), a view of ``state``."""
        p = self.num_parameters
        return state[p * p : self._m]

    def excitation(self, state: np.ndarray) -> float:
        """lambda_min(U) (0 if U is not finite)."""
        U = self.information_matrix(state)
        if not np.all(np.isfinite(U)):
            return 0.0
        return float(np.linalg.eigvalsh(0.5 * (U + U.T))[0])

    def rejected(self, state: np.ndarray) -> int:
        return int(state[self._m])

    def status(self, state: np.ndarray) -> np.ndarray:
        """[rejected count, e^{-delta t}] (the paper block's ``status``)."""
        return state[self._m : self._m + 2]

    def update(self, h: float, S, y) -> np.ndarray:
        """step on the internal state (for hardware callbacks); returns the
        estimate (a copy). Checks shapes and h."""
        S = np.ascontiguousarray(S, dtype=float)
        y = np.ascontiguousarray(y, dtype=float)
        n, p = self.num_outputs, self.num_parameters
        if S.shape != (n, p):
            raise ValueError(f"S must have shape ({n}, {p}), got {S.shape}")
        if y.shape != (n,):
            raise ValueError(f"y must have shape ({n},), got {y.shape}")
        h = float(h)
        if not (math.isfinite(h) and h > 0.0):
            raise ValueError(f"h must be finite and > 0, got {h!r}")
        self.step(self._state, h, S, y)
        return self.estimate(self._state).copy()

    @property
    def state(self) -> np.ndarray:
        """The internal state that ``update`` advances."""
        return self._state
