"""Concurrent learning with a history stack: ConcurrentLearningEstimator.

Layer: online (no pydrake). The protocol and the state layout are
drakeft.online.estimators.base's; the per-sample kernel is
drakeft.kernels.estimators.concurrent_step.
"""

from __future__ import annotations

import numpy as np

from drakeft.kernels.estimators import concurrent_step
from drakeft.online.estimators.base import OnlineEstimator, check_positive

__all__ = ["ConcurrentLearningEstimator"]


class ConcurrentLearningEstimator(OnlineEstimator):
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
        self.gain = check_positive("gain", gain)
        self.normalization = check_positive(
            "normalization", normalization, allow_zero=True
        )
        self.record_interval = check_positive(
            "record_interval", record_interval, allow_zero=True
        )
        self.novelty = check_positive("novelty", novelty, allow_zero=True)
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
        return concurrent_step(
            state, float(h), S, y, self.stack_size, c[0], c[1], c[2], c[3], *self._work
        )

    def excitation(self, state) -> float:
        """lambda_min(Omega) of the history stack."""
        return float(state[self.num_parameters + 1])
