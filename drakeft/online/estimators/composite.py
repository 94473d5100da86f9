"""The estimator part of Slotine and Li's composite adaptation: CompositeEstimator.

Layer: online (no pydrake). The protocol and the state layout are
drakeft.online.estimators.base's; the per-sample kernel is
drakeft.kernels.estimators.composite_step.
"""

from __future__ import annotations

import numpy as np

from drakeft.kernels.estimators import composite_step
from drakeft.online.estimators.base import OnlineEstimator, check_positive

__all__ = ["CompositeEstimator"]


class CompositeEstimator(OnlineEstimator):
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
        self.forgetting = check_positive("forgetting", forgetting, allow_zero=True)
        self.initial_gain = check_positive("initial_gain", initial_gain)
        if max_trace is None:
            max_trace = 10.0 * p * self.initial_gain
        self.max_trace = check_positive("max_trace", max_trace)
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
        return composite_step(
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
        return composite_step(
            state, float(h), S, y, drive, True, c[0], c[1], *self._work
        )

    def excitation(self, state) -> float:
        """1 / lambda_max(Gamma)."""
        return float(1.0 / np.linalg.eigvalsh(self.gain_matrix(state))[-1])
