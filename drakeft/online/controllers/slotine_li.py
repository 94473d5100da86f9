"""The classical Slotine-Li adaptive controller (the gradient-law baseline).

Layer: online. Imports numpy and drakeft.online only (no pydrake).
"""

from __future__ import annotations

from drakeft.online.controllers.checks import check_scalar
from drakeft.online.controllers.regressor_law import RegressorLaw

__all__ = ["SlotineLiController"]


class SlotineLiController(RegressorLaw):
    r"""The classical Slotine-Li adaptive controller, no Drake.

        tau = -K1 e_s + S_r(qddot_r, qdot_r, qdot, q) Phi_hat_r + tau_r,
        Phi_hat_r_dot = -Gamma S_r^T e_s,

    discretized by explicit Euler: Phi_k+1 = Phi_k - h Gamma S_r^T e_s, then
    tau_k with Phi_k+1. ``step(q, qdot, q_d, qdot_d, qddot_d, phi)`` returns
    (tau_k, Phi_k+1); drakeft.systems.controllers.SlotineLiController wraps it.

    Args:
        regressor, base_parameters: as for RegressorLaw.
        K1: damping gains (N m s/rad), > 0.
        K2: robust-term gains (N m), >= 0 (used only if ``robust`` != "none").
        adaptation_gain: Gamma (parameter units per second), > 0.
        lambda_: (1/s), > 0.
        time_step: h (s), > 0.
        robust, boundary_layer: the robust term; "none" (classical) by default.
        initial_parameters: Phi_hat_r(0); zeros by default.
    """

    def __init__(
        self,
        regressor,
        base_parameters=None,
        *,
        K1,
        K2=0.0,
        adaptation_gain: float,
        lambda_: float,
        time_step: float = 1e-3,
        robust: str = "none",
        boundary_layer: float = 0.5,
        initial_parameters=None,
    ):
        self._gamma = check_scalar("adaptation_gain (Gamma)", adaptation_gain)
        super().__init__(
            regressor,
            base_parameters,
            K1=K1,
            K2=K2,
            lambda_=lambda_,
            time_step=time_step,
            robust=robust,
            boundary_layer=boundary_layer,
            initial_parameters=initial_parameters,
        )

    def adapt(self, S_r, e_s, phi):
        """Phi_k+1 = Phi_k - h Gamma S_r^T e_s."""
        return phi - (self._h * self._gamma) * (S_r.T @ e_s)
