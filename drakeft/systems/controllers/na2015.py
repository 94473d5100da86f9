"""The estimation-error-driven adaptive law after [26] as a LeafSystem.

Layer: systems. The law is drakeft.online.controllers.Na2015Controller.
"""

from __future__ import annotations

from drakeft.online.controllers.na2015 import (
    Na2015Controller as OnlineNa2015Controller,
)
from drakeft.systems.controllers.base import RegressorController

__all__ = ["Na2015Controller"]


class Na2015Controller(RegressorController):
    r"""An estimation-error-driven adaptive law after [26] (Na et al. 2015).

    The exponential-convergence form of [26], written with this package's
    regressor and the U_c, B_c of eq. (13) in place of [26]'s filtered
    Lagrangian regressor (so it is "after [26]", not a reimplementation):

        tau = -K1 e_s + S_r Phi_hat_r + tau_r,
        Phi_hat_r_dot = -Gamma (S_r^T e_s + kappa (U_c Phi_hat_r - B_c)).

    U_c Phi_hat - B_c = -U_c Phi_tilde is the estimation error of (13); it is
    not normalized, so directions with small eigenvalues of U_c converge
    slowly. The stiff term kappa U_c is discretized by backward Euler:

        (I + h Gamma kappa U_c) Phi_k+1 = Phi_k - h Gamma S_r^T e_s + h Gamma kappa B_c.

    The law is drakeft.online.controllers.Na2015Controller (one
    implementation). Unlike the other controllers, its ``estimator`` input is
    [vec(U_c); B_c] (the estimator's ``information_matrix`` and
    ``information_vector`` outputs stacked), of size P (P + 1).

    .. pydrake_system::

        name: Na2015Controller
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
        K1, K2, lambda_, time_step, robust, boundary_layer: as for
            AdaptiveFiniteTimeController ("none" robust term by default).
        adaptation_gain: Gamma, > 0.
        error_gain: kappa (1/(units of U_c) per second / Gamma), > 0.
        initial_parameters: Phi_hat_r(0); zeros by default. With ``model``, a
            vector of size P_e is the whole Phi_hat_e(0), friction and armature
            included (the config's ``prior``: drakeft.experiments.dynamic.prior).
        model, model_base: the estimator's DynamicRegressor with joint terms
            and its BaseParameters: the law on [Phi_r; theta_f] (see the
            online law); ``get_output_port_estimated_parameters`` is then the
            port ``inertial_parameters`` (Phi_hat_r) and
            ``get_output_port_full_parameters`` the whole estimate.
    """

    def __init__(
        self,
        regressor,
        base_parameters=None,
        *,
        K1,
        K2=0.0,
        adaptation_gain: float,
        error_gain: float,
        lambda_: float,
        time_step: float = 1e-3,
        robust: str = "none",
        boundary_layer: float = 0.5,
        initial_parameters=None,
        model=None,
        model_base=None,
    ):
        law = OnlineNa2015Controller(
            regressor,
            base_parameters,
            K1=K1,
            K2=K2,
            adaptation_gain=adaptation_gain,
            error_gain=error_gain,
            lambda_=lambda_,
            time_step=time_step,
            robust=robust,
            boundary_layer=boundary_layer,
            initial_parameters=initial_parameters,
            model=model,
            model_base=model_base,
        )
        self._information_size = law.information_size
        super().__init__(law)
        self.declare_inertial_port(law)

    def _estimator_size(self) -> int:
        return self._information_size

    def law_inputs(self, context) -> tuple:
        """[vec(U_c); B_c] from the ``estimator`` input."""
        return (self._estimator.Eval(context),)
