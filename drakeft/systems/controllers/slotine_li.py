"""The classical Slotine-Li adaptive controller as a LeafSystem.

Layer: systems. The law is drakeft.online.controllers.SlotineLiController.
"""

from __future__ import annotations

from drakeft.online.controllers.slotine_li import (
    SlotineLiController as OnlineSlotineLiController,
)
from drakeft.systems.controllers.base import RegressorController

__all__ = ["SlotineLiController"]


class SlotineLiController(RegressorController):
    r"""The classical Slotine-Li adaptive controller (the gradient-law baseline).

        tau = -K1 e_s + S_r(qddot_r, qdot_r, qdot, q) Phi_hat_r + tau_r,
        Phi_hat_r_dot = -Gamma S_r^T e_s,

    discretized by explicit Euler; the law is
    drakeft.online.controllers.SlotineLiController (one implementation). The
    ``estimator`` input is present for port compatibility and unused.

    .. pydrake_system::

        name: SlotineLiController
        input_ports:
        - estimated_state
        - desired_state
        - desired_acceleration
        - estimator
        output_ports:
        - actuation
        - estimated_parameters

    Args:
        regressor, base_parameters: as for AdaptiveFiniteTimeController.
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
        super().__init__(
            OnlineSlotineLiController(
                regressor,
                base_parameters,
                K1=K1,
                K2=K2,
                adaptation_gain=adaptation_gain,
                lambda_=lambda_,
                time_step=time_step,
                robust=robust,
                boundary_layer=boundary_layer,
                initial_parameters=initial_parameters,
            )
        )
