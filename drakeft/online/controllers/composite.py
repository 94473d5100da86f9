"""Slotine and Li's composite adaptive controller (1989), as a plain class.

Layer: online. Imports numpy, math and drakeft.online/kernels only (no pydrake).
"""

from __future__ import annotations

import math
from time import perf_counter

import numpy as np

from drakeft.kernels.controllers import robust_torque, sliding_errors
from drakeft.online.controllers.checks import (
    check_model_and_base,
    check_regressor_and_base,
    check_scalar,
)
from drakeft.online.controllers.joint_terms import JointTermFeedforward
from drakeft.online.controllers.regressor_law import RegressorLaw
from drakeft.online.dynamic_estimators import CompositeEstimator

__all__ = [
    "COMPOSITE_FORGETTING",
    "COMPOSITE_INITIAL_GAIN",
    "COMPOSITE_PREDICTION_WEIGHT",
    "CompositeAdaptiveController",
    "ExtendedTrackingRegressor",
]

#: The composite controller's defaults, the one source for the online law, its
#: LeafSystem (drakeft.systems.controllers.CompositeAdaptiveController) and the
#: experiment's ``controller: !Composite`` (drakeft.experiments.dynamic): lambda_0
#: (1/s), p_0 and r. They differ from the composite *estimator*'s (kind
#: "composite" of drakeft.online.registry: CompositeEstimator's own 0.5 1/s and
#: 1e3) on purpose: in the controller P is also the tracking term's gain, and
#: p_0 = 1000 clipped Baxter's torque (see the LeafSystem's docstring).
COMPOSITE_FORGETTING = 5.0
COMPOSITE_INITIAL_GAIN = 100.0
COMPOSITE_PREDICTION_WEIGHT = 100.0


class ExtendedTrackingRegressor:
    """The tracking regressor on the estimator model's parameters
    Phi_e = [Phi_r; theta_f]: [S_r(q, qdot, qdot_r, qddot_r), Y_f(qdot_r,
    qddot_r)] in ``model_base``'s order (Y_f of JointTermFeedforward, the
    model's own Coulomb smoothing), shared by the composite and the Na2015
    laws. ValueError unless ``model`` (a DynamicRegressor) extends
    ``regressor`` and its base keeps the controller's inertial base columns.

    Attributes:
        joint_terms: the JointTermFeedforward of (model, model_base).
        num_parameters: P_e.
        inertial_positions: positions in Phi_e of the controller's inertial
            (base) parameters, in their order.
    """

    def __init__(self, regressor, base_parameters, model, model_base, lambda_):
        cols = check_model_and_base(model, model_base)
        n = int(regressor.num_joints)
        if int(model.num_joints) != n:
            raise ValueError(f"model has {model.num_joints} joints, the regressor {n}")
        self.joint_terms = JointTermFeedforward(model, model_base, lambda_=lambda_)
        self.num_parameters = int(cols.size)
        self._slot = np.flatnonzero(cols < 10 * n).astype(np.intp)
        self._columns = cols[self._slot].astype(np.intp)
        self._terms = np.flatnonzero(cols >= 10 * n).astype(np.intp)
        where = {int(c): k for k, c in enumerate(cols)}
        own = (
            np.arange(10 * n)
            if base_parameters is None
            else np.asarray(base_parameters.column_indices)
        )
        missing = [int(c) for c in own if int(c) not in where]
        if missing:
            raise ValueError(
                "model_base lacks the controller's inertial base columns "
                f"{missing[:5]}; use the same base_samples"
            )
        self.inertial_positions = np.asarray(
            [where[int(c)] for c in own], dtype=np.intp
        )

    def embed(self, phi_r):
        """Phi_e with ``phi_r`` in the inertial entries and theta_f = 0 (None
        stays None). A ``phi_r`` of size P_e is already a whole Phi_e (e.g. a
        prior with its friction and armature) and is returned as a copy."""
        if phi_r is None:
            return None
        phi_r = np.asarray(phi_r, dtype=float)
        if phi_r.shape == (self.num_parameters,):
            return phi_r.copy()
        phi = np.zeros(self.num_parameters)
        phi[self.inertial_positions] = phi_r
        return phi

    def inertial_part(self, phi):
        """The controller's Phi_r of ``phi``: ``phi`` itself (P), or the
        inertial entries of a whole Phi_e (P_e); None stays None."""
        if phi is None:
            return None
        phi = np.asarray(phi, dtype=float)
        if phi.shape == (self.num_parameters,):
            return phi[self.inertial_positions]
        return phi

    def assemble(self, S_full, v_r, vdot_r, out):
        """[S_r, Y_f] into ``out`` (N x P_e) from the full inertial Slotine-Li
        regressor ``S_full`` (N x 10 N); returns ``out``."""
        out[:, self._slot] = S_full[:, self._columns]
        out[:, self._terms] = self.joint_terms.columns(v_r, vdot_r)
        return out

    def regressor(self, inertial, q, v, v_r, vdot_r):
        """[S_r, Y_f] (a new array) with the InertialRegressor ``inertial``."""
        n = int(inertial.num_joints)
        S_full = inertial.slotine_li_unchecked(
            *(np.ascontiguousarray(a, dtype=float) for a in (q, v, v_r, vdot_r)),
            np.empty((n, 10 * n)),
        )
        return self.assemble(S_full, v_r, vdot_r, np.empty((n, self.num_parameters)))


class CompositeAdaptiveController(RegressorLaw):
    r"""Slotine and Li's composite adaptive controller, no Drake.

        tau = -K1 e_s + S_r(qddot_r, qdot_r, qdot, q) Phi_hat_r + tau_r,    (27)
        Phi_hat_r_dot = -P (S_r^T e_s + r S_f^T (S_f Phi_hat_r - tau_f)),
        d/dt P^-1 = -lambda(t) P^-1 + r S_f^T S_f,
        lambda(t) = lambda_0 (1 - trace(P) / k_0)   (bounded-gain forgetting).

    The adaptation is ``drakeft.online.CompositeEstimator.step_composite`` (one
    implementation) on the estimator state [Phi_hat; P; ...] with the drive
    S_r^T e_s, and tau_k is computed with Phi_hat_k+1.
    ``step(x, xd, qddot_d, S, y, phi, state, tau)`` runs one period in place
    on caller-owned arrays (no allocation); the LeafSystem
    drakeft.systems.controllers.CompositeAdaptiveController wraps it (see its
    docstring for the measured figures and the wiring).

    Args:
        regressor: drakeft.dynamics.InertialRegressor (``slotine_li``).
        base_parameters: drakeft.dynamics.BaseParameters, or None (full model);
            S and y of ``step`` must use the same coordinates.
        K1: damping gains (N m s/rad), N positive numbers (or one).
        K2: robust-term gains (N m), >= 0 (used only if ``robust`` != "none").
        lambda_: lambda of (25) (1/s), > 0.
        forgetting: lambda_0 of the bounded-gain forgetting (1/s), >= 0: 5.
        initial_gain: p_0 of P(0) = p_0 I, > 0: 100.
        max_trace: k_0 > P p_0, the bound on trace(P) (default 10 P p_0).
        prediction_weight: r of the prediction-error weight R = r I, > 0: 100.
        time_step: h (s), > 0.
        robust, boundary_layer: the robust term; "none" (classical) by default.
        initial_parameters: Phi_hat_r(0) (P, the inertial coordinates);
            zeros by default (and theta_hat_f(0) = 0 with ``model``). With
            ``model``, a vector of size P_e is the whole Phi_hat_e(0) (the
            prior's friction and armature included).
        model, model_base: the estimator's drakeft.dynamics.DynamicRegressor
            with joint terms (friction, armature) and its BaseParameters (or
            None): the law then runs on that model's parameters
            Phi_e = [Phi_r; theta_f] (P_e, in ``model_base``'s order): the
            tracking regressor is [S_r, Y_f(qdot_r, qddot_r)] (Y_f of
            JointTermFeedforward, the model's own Coulomb smoothing), so
            tau = (27) + (27f) with its own theta_hat_f, and S, y of ``step``
            are the prediction-error samples of ``model`` (its
            FilteredRegressor). ``model`` None: the inertial law above. See
            docs/real_signals_defaults.md section 1 for the stability argument.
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
        check_regressor_and_base(regressor, base_parameters)
        n = int(regressor.num_joints)
        p = int(base_parameters.num_base) if base_parameters is not None else 10 * n
        if initial_parameters is not None and np.iscomplexobj(initial_parameters):
            raise ValueError("initial_parameters must be real, got complex")
        self._ext = None
        phi_r0 = initial_parameters
        if model is not None:
            self._ext = ExtendedTrackingRegressor(
                regressor, base_parameters, model, model_base, lambda_
            )
            p = self._ext.num_parameters
            phi_r0 = self._ext.inertial_part(initial_parameters)
            initial_parameters = self._ext.embed(initial_parameters)
        self._weight = check_scalar("prediction_weight", prediction_weight)
        self._sqrt_weight = math.sqrt(self._weight)
        self._estimator_law = CompositeEstimator(
            p,
            n,
            forgetting=forgetting,
            initial_gain=initial_gain,
            max_trace=max_trace,
            initial_estimate=initial_parameters,
        )
        super().__init__(
            regressor,
            base_parameters,
            K1=K1,
            K2=K2,
            lambda_=lambda_,
            time_step=time_step,
            robust=robust,
            boundary_layer=boundary_layer,
            initial_parameters=phi_r0,
        )
        if self._ext is not None:
            self._p = p
            self._phi0 = (
                initial_parameters if initial_parameters is not None else np.zeros(p)
            )
        self._buf = np.empty((3, n))
        self._S_r = np.empty((n, p))
        self._drive = np.empty(p)
        self._S_weighted = np.empty((n, p))
        self._y_weighted = np.empty(n)
        self.rejected_index = p
        # compile (or load from numba's cache) now, not in the first update
        law = self._estimator_law
        law.step_composite(
            law.initial_state(), self._h, np.zeros((n, p)), np.zeros(n), np.zeros(p)
        )

    def slotine_li_regressor(self, q, v, v_r, vdot_r) -> np.ndarray:
        """The tracking regressor (N x P, a new array): S_r, or
        [S_r, Y_f(qdot_r, qddot_r)] in the model's base order with ``model``."""
        if self._ext is None:
            return super().slotine_li_regressor(q, v, v_r, vdot_r)
        return self._ext.regressor(self._regressor, q, v, v_r, vdot_r)

    @property
    def joint_terms(self):
        """The JointTermFeedforward of ``model`` (its Y_f), or None."""
        return None if self._ext is None else self._ext.joint_terms

    @property
    def inertial_positions(self) -> np.ndarray:
        """Positions in the parameter vector of the controller's inertial
        (base) parameters, in their order (all of them without ``model``)."""
        if self._ext is None:
            return np.arange(self._p)
        return self._ext.inertial_positions.copy()

    @property
    def estimator(self):
        """The drakeft.online.CompositeEstimator whose step this law runs."""
        return self._estimator_law

    def initial_state(self) -> np.ndarray:
        """The estimator state [Phi_hat; P; ...] at t = 0 (a new array)."""
        return self._estimator_law.initial_state()

    def gain_matrix(self, state) -> np.ndarray:
        """P (P x P) in the estimator ``state`` (a view)."""
        return self._estimator_law.gain_matrix(state)

    def step(self, x, xd, qdd_d, S, y, phi, state, tau, tracking_sign=1.0) -> None:
        """One control period in place: Phi_hat_k -> Phi_hat_k+1 in ``phi`` and
        ``state`` (the estimator's, whose first P entries it overwrites with
        ``phi`` first: the controller's Phi_hat is the truth), tau_k into ``tau``.

        x = [q; qdot], xd = [q_d; qdot_d] (rad, rad/s), qdd_d (rad/s^2); S (N x
        P), y (N,) the prediction-error sample. ``tracking_sign`` multiplies the
        tracking term S_r^T e_s (+1 is Slotine and Li's; tests flip it)."""
        n, p = self._n, self._p
        v_r, vdot_r, e_s = self._buf
        sliding_errors(
            x[:n], x[n:], xd[:n], xd[n:], qdd_d, self._lambda, v_r, vdot_r, e_s
        )
        t1 = perf_counter()
        S_full = self._regressor.slotine_li_unchecked(
            x[:n], x[n:], v_r, vdot_r, self._S_full
        )
        if self._ext is None:
            S_r = np.take(S_full, self._cols, axis=1, out=self._S_r)
        else:
            S_r = self._ext.assemble(S_full, v_r, vdot_r, self._S_r)
        self.timing["regressor"] += perf_counter() - t1
        drive = np.dot(e_s, S_r, out=self._drive)  # S_r^T e_s
        if tracking_sign != 1.0:
            drive *= tracking_sign
        if self._weight != 1.0:  # R = r I: the law on (sqrt(r) S, sqrt(r) y)
            S = np.multiply(S, self._sqrt_weight, out=self._S_weighted)
            y = np.multiply(y, self._sqrt_weight, out=self._y_weighted)
        state[:p] = phi
        self._estimator_law.step_composite(state, self._h, S, y, drive)
        phi[:] = state[:p]
        robust_torque(
            self._K1,
            e_s,
            S_r,
            phi,
            self._K2,
            self._robust_code,
            self._boundary_layer,
            tau,
        )
