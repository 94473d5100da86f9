"""The joint-term feedforward (27f) of the Slotine-Li law, as a plain class.

Layer: online. Imports numpy, math and drakeft.kernels only (no pydrake).
"""

from __future__ import annotations

import math

import numpy as np

from drakeft.kernels.controllers import sliding_errors
from drakeft.online.controllers.checks import check_model_and_base, check_scalar

__all__ = ["TERM_CODE", "JointTermFeedforward"]

#: Codes of the joint terms in JointTermFeedforward (drakeft.dynamics.JointModel).
TERM_CODE = {"viscous": 0, "coulomb": 1, "offset": 2, "armature": 3}


class JointTermFeedforward:
    r"""The joint-term part of the Slotine-Li feedforward, from the estimate.

    When the estimator's model (drakeft.dynamics.DynamicRegressor) has joint
    terms, its parameters are Phi_e = [Phi_inertial; theta_f], and the plant's
    torque balance is M qddot + C qdot + g + f(qdot) = tau with

        f_i(v) = f_v,i v_i + f_c,i phi(v_i) + f_o,i + I_a,i vdot_i,
        phi(v) = tanh(v / v_s)  (sign(v) for v_s = 0),

    the model's own smoothing (JointModel, the plant's CoulombFriction). The
    inertial part is compensated by the adaptive controller's S_r Phi_hat_r
    (27); this adds, evaluated at the reference of (25),

        tau_f = Y_f(qdot_r, qddot_r) theta_hat_f
              = f_v qdot_r + f_c phi(qdot_r) + f_o + I_a qddot_r,          (27f)

    with theta_hat_f the estimator's reported estimate (its joint-term base
    parameters; an armature column that the base-parameter reduction merged
    into an inertial one, e.g. "Izz(link 1) + Ia(joint 1)", is already in
    S_r Phi_hat_r and is not repeated here).

    Stability (the argument relied on). With qdot = qdot_r + e_s, the closed
    loop of (27) + (27f) is

        M e_s_dot + C e_s + K1 e_s - tau_r
            = S_r dPhi_r + Y_f dtheta_f - [f_v e_s + f_c (phi(qdot) - phi(qdot_r))],

    with dPhi_r = Phi_hat_r - Phi_r and dtheta_f = theta_hat_f - theta_f. The
    bracket is dissipative: e_s^T f_v e_s >= 0 and, phi being non-decreasing,
    (phi(qdot_i) - phi(qdot_r,i)) e_s,i >= 0 (f_v, f_c >= 0). So with
    V = 1/2 e_s^T M e_s + 1/(2 Gamma_d) ||dPhi_r||^2 the derivative gains the
    term -e_s^T bracket <= 0 on top of (29)'s analysis, and the only new input
    is Y_f dtheta_f: bounded (Y_f is bounded along a bounded reference, and so
    is theta_hat_f once the estimator's information is positive definite), and
    zero from the estimator's finite convergence time on (Theorem 2: theta_hat_f
    = theta_f exactly without noise). Before that, K1 and the robust term K2
    bound e_s (input-to-state stable in the bounded input); after it, the
    paper's argument for (27), (29) applies unchanged, with the extra
    dissipation. Evaluating at qdot_r rather than at the measured qdot keeps
    the steep phi(v) out of the sampled loop (phi'(0) = 1/v_s would act as a
    sampled positive feedback of gain f_c/v_s through phi(qdot_k)) and keeps the
    velocity noise out of the torque.

    Args:
        model: the estimator's drakeft.dynamics.DynamicRegressor.
        base_parameters: its BaseParameters, or None (all its parameters).
        lambda_: lambda of (25) (1/s), > 0.
    """

    def __init__(self, model, base_parameters=None, *, lambda_: float):
        cols = check_model_and_base(model, base_parameters)
        n = int(model.num_joints)
        self._n = n
        self._num_estimate = int(cols.size)
        self._lambda = check_scalar("lambda", lambda_)
        jm = model.joint_model
        self._vs = float(jm.coulomb_velocity)
        terms = jm.terms
        index, code, joint = [], [], []
        for k, c in enumerate(cols):
            if c < 10 * n:
                continue
            t, j = divmod(int(c) - 10 * n, n)
            index.append(k)
            code.append(TERM_CODE[terms[t]])
            joint.append(j)
        self._index = np.asarray(index, dtype=np.intp)
        self._code = np.asarray(code, dtype=np.intp)
        self._joint = np.asarray(joint, dtype=np.intp)
        names = (
            model.parameter_names
            if base_parameters is None
            else tuple(base_parameters.names)
        )
        self._names = tuple(names[k] for k in index)

    @property
    def num_joints(self) -> int:
        return self._n

    @property
    def num_estimate(self) -> int:
        """Size of the estimator's estimate this reads."""
        return self._num_estimate

    @property
    def parameter_names(self) -> tuple[str, ...]:
        """The estimate's joint-term parameters this uses, in order."""
        return self._names

    def columns(self, v_r, vdot_r) -> np.ndarray:
        """Y_f (N x F): the joint-term columns at (qdot_r, qddot_r)."""
        n = self._n
        v_r = np.asarray(v_r, dtype=float)
        vdot_r = np.asarray(vdot_r, dtype=float)
        Y = np.zeros((n, self._index.size))
        for f, (c, j) in enumerate(zip(self._code, self._joint, strict=True)):
            if c == 0:
                Y[j, f] = v_r[j]
            elif c == 1:
                Y[j, f] = (
                    math.tanh(v_r[j] / self._vs) if self._vs > 0 else np.sign(v_r[j])
                )
            elif c == 2:
                Y[j, f] = 1.0
            else:
                Y[j, f] = vdot_r[j]
        return Y

    def torque(self, q, qdot, q_d, qdot_d, qddot_d, estimate) -> np.ndarray:
        """tau_f (N m, (N,)) of (27f) for the estimator's ``estimate``."""
        n = self._n
        est = np.asarray(estimate, dtype=float)
        if est.shape != (self._num_estimate,):
            raise ValueError(
                f"estimate must have {self._num_estimate} entries, got {est.shape}"
            )
        args = [np.ascontiguousarray(a, dtype=float) for a in (q, qdot, q_d, qdot_d)]
        qdd = np.ascontiguousarray(qddot_d, dtype=float)
        v_r, vdot_r, e_s = np.empty(n), np.empty(n), np.empty(n)
        sliding_errors(*args, qdd, self._lambda, v_r, vdot_r, e_s)
        return self.columns(v_r, vdot_r) @ est[self._index]
