"""An estimation-error-driven adaptive law after [26] (Na et al. 2015).

Layer: online. Imports numpy and drakeft.online only (no pydrake).
"""

from __future__ import annotations

from time import perf_counter

import numpy as np

from drakeft.online.controllers.checks import check_scalar
from drakeft.online.controllers.composite import ExtendedTrackingRegressor
from drakeft.online.controllers.regressor_law import RegressorLaw

__all__ = ["Na2015Controller"]


class Na2015Controller(RegressorLaw):
    r"""An estimation-error-driven adaptive law after [26], no Drake.

    The exponential-convergence form of [26], written with this package's
    regressor and the U_c, B_c of eq. (13) in place of [26]'s filtered
    Lagrangian regressor (so it is "after [26]", not a reimplementation):

        tau = -K1 e_s + S_r Phi_hat_r + tau_r,
        Phi_hat_r_dot = -Gamma (S_r^T e_s + kappa (U_c Phi_hat_r - B_c)).

    U_c Phi_hat - B_c = -U_c Phi_tilde is the estimation error of (13); it is
    not normalized, so directions with small eigenvalues of U_c converge
    slowly. The stiff term kappa U_c is discretized by backward Euler:

        (I + h Gamma kappa U_c) Phi_k+1 = Phi_k - h Gamma S_r^T e_s + h Gamma kappa B_c.

    ``step(q, qdot, q_d, qdot_d, qddot_d, phi, information)`` returns (tau_k,
    Phi_k+1), with ``information`` = [vec(U_c); B_c] (P (P + 1),
    row-major U_c); drakeft.systems.controllers.Na2015Controller wraps it.

    Args:
        regressor, base_parameters: as for RegressorLaw.
        K1, K2, lambda_, time_step, robust, boundary_layer: as for
            SlotineLiController ("none" robust term by default).
        adaptation_gain: Gamma, > 0.
        error_gain: kappa (1/(units of U_c) per second / Gamma), > 0.
        initial_parameters: Phi_hat_r(0); zeros by default. With ``model``,
            a vector of size P_e is the whole Phi_hat_e(0) (the prior's
            friction and armature included).
        model, model_base: the estimator's DynamicRegressor with joint terms
            and its BaseParameters: the law then runs on the model's
            parameters Phi_e = [Phi_r; theta_f] with the tracking regressor
            [S_r, Y_f(qdot_r, qddot_r)] (ExtendedTrackingRegressor), so tau is
            (27) + (27f) with its own theta_hat_f, and ``information`` is the
            estimator's on Phi_e (P_e (P_e + 1)). None: the inertial law.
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
        self._ext = None
        if model is not None:
            self._ext = ExtendedTrackingRegressor(
                regressor, base_parameters, model, model_base, lambda_
            )
        self._gamma = check_scalar("adaptation_gain (Gamma)", adaptation_gain)
        self._kappa = check_scalar("error_gain (kappa)", error_gain)
        super().__init__(
            regressor,
            base_parameters,
            K1=K1,
            K2=K2,
            lambda_=lambda_,
            time_step=time_step,
            robust=robust,
            boundary_layer=boundary_layer,
            initial_parameters=(
                initial_parameters
                if self._ext is None
                else self._ext.inertial_part(initial_parameters)
            ),
        )
        if self._ext is not None:
            self._p = self._ext.num_parameters
            phi0 = self._ext.embed(initial_parameters)
            self._phi0 = phi0 if phi0 is not None else np.zeros(self._p)
        self._eye = np.eye(self._p)

    def slotine_li_regressor(self, q, v, v_r, vdot_r) -> np.ndarray:
        """S_r, or [S_r, Y_f(qdot_r, qddot_r)] with ``model`` (N x P)."""
        if self._ext is None:
            return super().slotine_li_regressor(q, v, v_r, vdot_r)
        t1 = perf_counter()
        S = self._ext.regressor(self._regressor, q, v, v_r, vdot_r)
        self.timing["regressor"] += perf_counter() - t1
        return S

    @property
    def joint_terms(self):
        """The JointTermFeedforward of ``model`` (its Y_f), or None."""
        return None if self._ext is None else self._ext.joint_terms

    @property
    def inertial_positions(self) -> np.ndarray:
        """Positions in Phi_hat of the controller's inertial parameters."""
        if self._ext is None:
            return np.arange(self._p)
        return self._ext.inertial_positions.copy()

    @property
    def information_size(self) -> int:
        """P (P + 1), the size of [vec(U_c); B_c]."""
        return self._p * (self._p + 1)

    def adapt(self, S_r, e_s, phi, information):
        """Phi_k+1 by the backward-Euler step above."""
        p = self._p
        U = information[: p * p].reshape(p, p)
        B = information[p * p :]
        c = self._h * self._gamma
        rhs = phi - c * (S_r.T @ e_s) + (c * self._kappa) * B
        return np.linalg.solve(self._eye + (c * self._kappa) * U, rhs)
