"""Slotine and Li's composite adaptive controller (1989) as a LeafSystem.

Layer: systems. The law is drakeft.online.controllers.CompositeAdaptiveController.
"""

from __future__ import annotations

import time

import numpy as np
from pydrake.systems.framework import BasicVector

from drakeft.online.controllers.composite import (
    COMPOSITE_FORGETTING,
    COMPOSITE_INITIAL_GAIN,
    COMPOSITE_PREDICTION_WEIGHT,
)
from drakeft.online.controllers.composite import (
    CompositeAdaptiveController as OnlineCompositeAdaptiveController,
)
from drakeft.systems.controllers.base import RegressorController

__all__ = ["CompositeAdaptiveController", "TRACKING_TERM_SIGN"]

#: Sign of the tracking term S_r^T e_s in CompositeAdaptiveController's law,
#: read at every update: +1 is Slotine and Li's (Phi_hat_dot = -P (S_r^T e_s +
#: ...)). Tests set it to -1 to check that they would catch a flipped sign.
TRACKING_TERM_SIGN = 1.0


class CompositeAdaptiveController(RegressorController):
    r"""Slotine and Li's composite adaptive controller (Slotine and Li 1989,
    "Composite adaptive control of robot manipulators", Automatica 25(4)).

        tau = -K1 e_s + S_r(qddot_r, qdot_r, qdot, q) Phi_hat_r + tau_r,    (27)
        Phi_hat_r_dot = -P (S_r^T e_s + r S_f^T (S_f Phi_hat_r - tau_f)),
        d/dt P^-1 = -lambda(t) P^-1 + r S_f^T S_f,
        lambda(t) = lambda_0 (1 - trace(P) / k_0)   (bounded-gain forgetting),

    with e_s, qdot_r, qddot_r of eq. (25) (corrected sign, see the module
    docstring). The adaptation is driven by the tracking error (the Slotine-Li
    term S_r^T e_s) *and* by the torque-prediction error S_f Phi_hat - tau_f of
    a measurement model y = S Phi: the filtered (momentum-form) regressor and
    torque of ``drakeft.systems.regressors.FilteredRegressor``, or the
    acceleration form of ``AccelerationRegressor``, in this controller's
    parameter coordinates (the same BaseParameters). The law is
    ``drakeft.online.CompositeEstimator.step_composite`` (one implementation,
    run by the plain drakeft.online.controllers.CompositeAdaptiveController):
    over one control period h, P first (Woodbury, exact forgetting factor
    e^{-lambda h}), then Phi_hat by backward Euler on the prediction-error term
    and forward Euler on the tracking term, with P_k+1. As in the other
    controllers, the update at t_k advances Phi_hat_k -> Phi_hat_k+1 with the
    inputs at t_k and then computes tau_k with Phi_hat_k+1, held over the
    period (no direct feedthrough from any input).

    Wiring: the prediction-error data come in on two extra inputs,
    ``regressor`` (S, N x P row-major) and ``torque`` (y, N), named as the
    regressor blocks' outputs (and EstimatorSystem's inputs), so a regressor
    block connects to this controller exactly as to an estimator. The
    ``estimator`` input (size P) is kept for port compatibility and is unused:
    the composite controller is its own estimator. A FilteredRegressor
    updating at the controller's instants gives at t_k the sample it formed at
    t_k-1 (Drake evaluates an instant's updates on the pre-update state): a
    consistent sample one period old, which the law only needs to satisfy
    S Phi = y. A sample with a non-finite entry (or a non-finite tracking term)
    is rejected: Phi_hat and P are held for that period, tau is computed with
    the held Phi_hat, and ``rejected_count`` counts it.

    The prediction-error weight R = r I of Slotine and Li's law is applied by
    running the kernel on (sqrt(r) S, sqrt(r) y). It sets the estimate's floor:
    the sampled loop keeps a tracking error at the true parameters (ZOH torque),
    so the law's equilibrium is biased by about (r S^T S)^-1 S_r^T e_s.
    Measured on Baxter (paper's K1, lambda = 5, 2 kHz, acceleration regressor,
    10 s, p_0 = 100, lambda_0 = 2): r = 1, 100, 1000 ended at relative
    base-parameter errors 1.5e-5, 1.6e-7, 2.2e-8 (at 5 s: 3.1e-5, 8.3e-5,
    3.3e-4: a larger r shrinks P, the tracking term's gain). 30-s runs with the
    defaults (benchmarks/bench_composite_loop.py): tracking RMSE after 5 s
    1.06e-5 rad and final relative error 1.2e-6 with the filtered regressor
    (l = 0.02 s; its O(h^2) residual is the floor), 1.07e-5 rad and 3.0e-7
    with the acceleration regressor; 1 % reached at 1.4 and 2.2 s (FT law:
    3.8 s).

    .. pydrake_system::

        name: CompositeAdaptiveController
        input_ports:
        - estimated_state
        - desired_state
        - desired_acceleration
        - estimator
        - regressor
        - torque
        output_ports:
        - actuation
        - estimated_parameters
        - rejected_count
        - inertial_parameters (with joint terms only)

    Args:
        regressor: drakeft.dynamics.InertialRegressor (``slotine_li``).
        base_parameters: drakeft.dynamics.BaseParameters, or None (full model);
            the ``regressor``/``torque`` inputs must use the same coordinates.
        K1: damping gains (N m s/rad), N positive numbers (or one).
        K2: robust-term gains (N m), >= 0 (used only if ``robust`` != "none").
        lambda_: lambda of (25) (1/s), > 0.
        forgetting: lambda_0 of the bounded-gain forgetting (1/s), >= 0: 5
            (Baxter, 5-s runs, p_0 = 100, r = 1: lambda_0 = 0.5 ended at 5e-4,
            2 at 1.8e-5; the prior P(0)^-1 fades as e^{-lambda_0 t}).
        initial_gain: p_0 of P(0) = p_0 I (parameter units^2 per (N m)^2 s),
            > 0: 100. It is also the tracking term's gain until the data
            shrink P (Baxter, r = 1: p_0 = 1000 clipped the torque).
        max_trace: k_0 > P p_0, the bound on trace(P) (default 10 P p_0).
        prediction_weight: r of the prediction-error weight R = r I, > 0: 100.
        time_step: h (s), > 0.
        robust, boundary_layer: the robust term; "none" (classical) by default.
        initial_parameters: Phi_hat_r(0); zeros by default. With ``model``, a
            vector of size P_e is the whole Phi_hat_e(0), friction and armature
            included (the config's ``prior``: drakeft.experiments.dynamic.prior).
        model, model_base: the estimator's DynamicRegressor with joint terms
            and its BaseParameters (see the online law): the law then adapts
            Phi_e = [Phi_r; theta_f] with the tracking regressor
            [S_r, Y_f(qdot_r, qddot_r)] and commands (27) + (27f); the
            ``regressor``/``torque`` inputs are then ``model``'s samples (N x
            P_e). The state output ``estimated_parameters`` is Phi_e (also
            ``get_output_port_full_parameters``), while
            ``get_output_port_estimated_parameters`` returns the port
            ``inertial_parameters``: Phi_hat_r in the controller's P
            coordinates, what the experiment logs against Phi_r. None: the
            inertial law (no extra port).
    """

    def __init__(
        self,
        regressor,
        base_parameters=None,
        *,
        K1,
        K2=0.0,
        lambda_: float,
        forgetting: float = COMPOSITE_FORGETTING,
        initial_gain: float = COMPOSITE_INITIAL_GAIN,
        max_trace: float | None = None,
        prediction_weight: float = COMPOSITE_PREDICTION_WEIGHT,
        time_step: float = 1e-3,
        robust: str = "none",
        boundary_layer: float = 0.5,
        initial_parameters=None,
        model=None,
        model_base=None,
    ):
        law = OnlineCompositeAdaptiveController(
            regressor,
            base_parameters,
            K1=K1,
            K2=K2,
            lambda_=lambda_,
            forgetting=forgetting,
            initial_gain=initial_gain,
            max_trace=max_trace,
            prediction_weight=prediction_weight,
            time_step=time_step,
            robust=robust,
            boundary_layer=boundary_layer,
            initial_parameters=initial_parameters,
            model=model,
            model_base=model_base,
        )
        super().__init__(law, initial_extra_state=law.initial_state())
        n, p = self._n, self._p
        self._measurement_regressor = self.DeclareVectorInputPort(
            "regressor", BasicVector(n * p)
        )
        self._measurement_torque = self.DeclareVectorInputPort("torque", BasicVector(n))
        self._rejected = self.DeclareVectorOutputPort(
            "rejected_count",
            BasicVector(1),
            lambda c, out: out.SetAtIndex(
                0, c.get_discrete_state(self._extra_index).GetAtIndex(p)
            ),
            prerequisites_of_calc={self.xd_ticket()},
        )
        self.declare_inertial_port(law)

    @property
    def law(self):
        """The drakeft.online.CompositeEstimator whose step this block runs."""
        return self._law.estimator

    @property
    def control_law(self):
        """The drakeft.online.controllers.CompositeAdaptiveController it runs."""
        return self._law

    def get_input_port_regressor(self):
        return self._measurement_regressor

    def get_input_port_torque(self):
        return self._measurement_torque

    def get_output_port_rejected_count(self):
        return self._rejected

    def gain_matrix(self, context) -> np.ndarray:
        """P (P x P) held in ``context`` (a copy)."""
        x = context.get_discrete_state(self._extra_index).CopyToVector()
        return self._law.gain_matrix(x).copy()

    def _update(self, context, discrete_state):
        # One pass over preallocated buffers (no allocation per step): the law's
        # step on the estimator state in place. Drake initializes
        # discrete_state to the current values.
        t0 = time.perf_counter()
        n, p = self._n, self._p
        self._law.step(
            self._estimated_state.Eval(context),
            self._desired_state.Eval(context),
            self._desired_acceleration.Eval(context),
            self._measurement_regressor.Eval(context).reshape(n, p),
            self._measurement_torque.Eval(context),
            discrete_state.get_mutable_value(self._phi_index),
            discrete_state.get_mutable_value(self._extra_index),
            discrete_state.get_mutable_value(self._tau_index),
            TRACKING_TERM_SIGN,
        )
        self.timing["update"] += time.perf_counter() - t0
        self.timing["calls"] += 1
