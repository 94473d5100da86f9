"""Dynamic regressor extension and mixing (DREM): DremEstimator.

Layer: online (no pydrake). The protocol and the state layout are
drakeft.online.estimators.base's; the per-sample kernel is
drakeft.kernels.estimators.drem_step.
"""

from __future__ import annotations

import numpy as np

from drakeft.kernels.estimators import drem_step
from drakeft.online.estimators.base import OnlineEstimator, check_positive

__all__ = ["DremEstimator"]


class DremEstimator(OnlineEstimator):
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
        self.forgetting = check_positive("forgetting", forgetting)
        self.gain = check_positive("gain", gain)
        self.min_reciprocal_condition = check_positive(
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
        return drem_step(state, float(h), S, y, c[0], c[1], c[2], *self._work)

    def excitation(self, state) -> float:
        """Delta in [0, 1] (see the class docstring)."""
        return float(state[self.num_parameters + 1])
