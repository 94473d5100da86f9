"""The natural adaptive law as a Drake controller (continuous time).

Layer: systems. Wraps drakeft.online.natural (the numerics) and
drakeft.dynamics.InertialRegressor (S_r); edits neither.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from drakeft.online.natural import (
    NaturalAdaptiveLaw,
    natural_rate,
    phi_from_pseudo_inertia,
    pseudo_inertia,
    regressor_dual,
    sliding_error,
)

__all__ = ["NaturalAdaptiveController"]


class NaturalAdaptiveController(LeafSystem):
    r"""Slotine-Li control with the natural adaptive law, in continuous time.

        e_q = q - q_d,  qdot_r = qdot_d - lambda e_q,  s = qdot - qdot_r,
        tau = S_r(q, qdot, qdot_r, qddot_r) Phi_hat - K s,
        dP_hat_i/dt = -(1/gamma) P_hat_i B_i P_hat_i,  B_i = dual(S_r,i^T s)

    (Lee, Kwon and Park, IROS 2018; drakeft.online.natural). With the plant's
    M, C and g equal to the regressor's model, V = s^T M s / 2
    + gamma sum_i d(P_i || P_hat_i) has dV/dt = -s^T K s. The continuous state
    is [Phi_hat (10 N, the standard parameters of P_hat); W], with
    W = int s^T K s dt (J) the energy dissipated so far, for checking
    V(t) + W(t) = V(0). Phi_hat is integrated by the simulator's integrator:
    it stays in the physical set to the integrator's accuracy (the sampled,
    exactly positive definite controller is
    drakeft.systems.controllers.natural.NaturalAdaptiveController).

    .. pydrake_system::

        name: NaturalAdaptiveController
        input_ports:
        - estimated_state
        - desired_state
        - desired_acceleration
        output_ports:
        - actuation
        - estimated_parameters

    Args:
        regressor: drakeft.dynamics.InertialRegressor of the arm (N joints).
        K: damping gains (N m s/rad), one or N, > 0.
        lambda_: lambda (1/s), > 0.
        adaptation_gain: gamma (> 0), see NaturalAdaptiveLaw.
        initial_parameters: Phi_hat(0) (10 N), physically consistent per link.
    """

    def __init__(self, regressor, *, K, lambda_, adaptation_gain, initial_parameters):
        super().__init__()
        n = int(regressor.num_joints)
        self._n = n
        self._regressor = regressor
        law = NaturalAdaptiveLaw(n, adaptation_gain)  # checks gamma
        self._gamma = law.gamma
        self._P0 = law.initial_state(initial_parameters)  # checks consistency
        K = np.asarray(K, dtype=float)
        self._K = np.full(n, float(K)) if K.ndim == 0 else K.copy()
        if self._K.shape != (n,) or not np.all(self._K > 0):
            raise ValueError(f"K must be 1 or {n} numbers > 0, got {K.tolist()}")
        self._lambda = float(lambda_)
        if not self._lambda > 0:
            raise ValueError(f"lambda_ must be > 0, got {lambda_!r}")
        phi0 = np.asarray(initial_parameters, dtype=float).reshape(-1)
        self._x_in = self.DeclareVectorInputPort("estimated_state", 2 * n)
        self._xd_in = self.DeclareVectorInputPort("desired_state", 2 * n)
        self._a_in = self.DeclareVectorInputPort("desired_acceleration", n)
        self.DeclareContinuousState(BasicVector(np.concatenate([phi0, [0.0]])))
        self._tau_out = self.DeclareVectorOutputPort(
            "actuation", n, self._calc_actuation
        )
        self._phi_out = self.DeclareVectorOutputPort(
            "estimated_parameters",
            10 * n,
            lambda c, out: out.SetFromVector(
                c.get_continuous_state_vector().CopyToVector()[: 10 * n]
            ),
            prerequisites_of_calc={self.xc_ticket()},
        )

    def get_input_port_estimated_state(self):
        return self._x_in

    def get_input_port_desired_state(self):
        return self._xd_in

    def get_input_port_desired_acceleration(self):
        return self._a_in

    def get_output_port_actuation(self):
        return self._tau_out

    def sliding_error(self, q, v, q_d, v_d, a_d):
        """(qdot_r, qddot_r, s) (drakeft.online.natural.sliding_error)."""
        return sliding_error(q, v, q_d, v_d, a_d, self._lambda)

    def _terms(self, context):
        n = self._n
        x = self._x_in.Eval(context)
        xd = self._xd_in.Eval(context)
        a_d = self._a_in.Eval(context)
        q, v = x[:n], x[n:]
        v_r, a_r, s = self.sliding_error(q, v, xd[:n], xd[n:], a_d)
        S = self._regressor.slotine_li(q, v, v_r, a_r)
        phi = context.get_continuous_state_vector().CopyToVector()[: 10 * n]
        return S, s, phi

    def _calc_actuation(self, context, output):
        S, s, phi = self._terms(context)
        output.SetFromVector(S @ phi - self._K * s)

    def DoCalcTimeDerivatives(self, context, derivatives):
        n = self._n
        S, s, phi = self._terms(context)
        B = regressor_dual((S.T @ s).reshape(n, 10))
        P = pseudo_inertia(phi.reshape(n, 10))
        dP = natural_rate(P, B, self._gamma)
        rate = np.concatenate(
            [phi_from_pseudo_inertia(dP).reshape(-1), [float(s @ (self._K * s))]]
        )
        derivatives.get_mutable_vector().SetFromVector(rate)
