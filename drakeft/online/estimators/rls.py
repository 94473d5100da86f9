"""Recursive least squares with forgetting and a bounded trace: RlsEstimator.

Layer: online (no pydrake). The protocol and the state layout are
drakeft.online.estimators.base's; the per-sample kernel is
drakeft.kernels.estimators.rls_step.
"""

from __future__ import annotations

import numpy as np

from drakeft.kernels.estimators import rls_step
from drakeft.online.estimators.base import OnlineEstimator, check_positive

__all__ = ["RlsEstimator"]


class RlsEstimator(OnlineEstimator):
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
        self.forgetting = check_positive("forgetting", forgetting, allow_zero=True)
        self.initial_covariance = check_positive(
            "initial_covariance", initial_covariance
        )
        if max_trace is None:
            max_trace = 10.0 * p * self.initial_covariance
        self.max_trace = check_positive("max_trace", max_trace)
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
        return rls_step(state, float(h), S, y, c[0], c[1], *self._work)

    def excitation(self, state) -> float:
        """1 / lambda_max(P) (units of the information S^T S)."""
        return float(1.0 / np.linalg.eigvalsh(self.covariance(state))[-1])
