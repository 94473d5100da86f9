"""The normalized gradient estimator: GradientEstimator.

Layer: online (no pydrake). The protocol and the state layout are
drakeft.online.estimators.base's; the per-sample kernel is
drakeft.kernels.estimators.gradient_step.
"""

from __future__ import annotations

import numpy as np

from drakeft.kernels.estimators import gradient_step
from drakeft.online.estimators.base import OnlineEstimator, check_positive

__all__ = ["GradientEstimator"]


class GradientEstimator(OnlineEstimator):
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
            self._gain = np.full(p, check_positive("gain", gain))
        else:
            g = np.asarray(gain, dtype=float)
            if g.shape != (p,) or not np.all(np.isfinite(g) & (g > 0)):
                raise ValueError(
                    f"gain must be a number or ({p},) finite entries > 0, got {gain!r}"
                )
            self._gain = g.copy()
        self.normalization = check_positive(
            "normalization", normalization, allow_zero=True
        )
        self._consts = np.array([self.normalization])
        self._work = (np.zeros((n, n)), np.zeros((n, n)), np.zeros(n), np.zeros(n))

    @property
    def gain(self) -> np.ndarray:
        """The diagonal of Gamma (P,)."""
        return self._gain.copy()

    def step(self, state, h: float, S, y) -> bool:
        state, S, y = self._inputs(state, S, y)
        return gradient_step(
            state, float(h), S, y, self._gain, self._consts[0], *self._work
        )

    def excitation(self, state) -> float:
        """||S||_F^2 of the last accepted sample."""
        return float(state[self.num_parameters + 1])
