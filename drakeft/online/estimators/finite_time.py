"""The finite-time dynamic-parameter estimator of Section III-B as a Drake-free class.

Layer: online (no pydrake). Measurement model y = S Phi (+ noise) with S (N x P)
and y (N,): S = S_r(q, qdot, qddot) and y = tau for the paper's acceleration form,
S = S_f and y = tau_f for the filtered (acceleration-free) form (see
drakeft.dynamics.MomentumFilter). drakeft.systems.estimators.EstimatorSystem
wraps any estimator of this protocol in a LeafSystem; the fused paper block
drakeft.systems.dynamic_estimator.DynamicFiniteTimeEstimator runs the same kernel
(drakeft.kernels.finite_time.ft_update).
"""

from __future__ import annotations

import math

import numpy as np

from drakeft.kernels.finite_time import ft_step, ft_update, information_step_kernel

__all__ = ["FiniteTimeEstimator", "ft_update", "information_step"]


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
    rcond = information_step_kernel(
        U, B, S, tau, float(decay), float(h), float(shift), L, x
    )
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
        return ft_step(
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
