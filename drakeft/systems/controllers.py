"""Discrete-time joint controllers of Section IV (eqs. 25-29) and their baselines.

Every controller here has the same ports, so a baseline is swapped without
rewiring:

- inputs ``estimated_state`` [q; qdot] (rad, rad/s), ``desired_state``
  [q_d; qdot_d] (rad, rad/s), ``desired_acceleration`` qddot_d (rad/s^2) and
  ``estimator`` (Q B_c of DynamicFiniteTimeEstimator; unused by some);
- outputs ``actuation`` tau (N m) and ``estimated_parameters`` Phi_hat.

Each runs a periodic discrete update at ``time_step`` (the control period). It
holds tau in discrete state and outputs it (zero-order hold), so it has no
direct feedthrough and the loop plant -> estimator -> controller -> plant is not
algebraic. At the update at t_k the adaptive controllers first advance the
estimate Phi_hat_k -> Phi_hat_k+1 with the inputs at t_k, then compute tau_k
with Phi_hat_k+1 (a semi-implicit, symplectic-Euler-like ordering). Using
Phi_hat_k instead makes the sampled adaptation loop (gradient term through the
arm's inertia) forward Euler, which is unstable at a far lower gain.

Error signals (25) with the sign of qdot_r corrected (NOTES.md): the paper's
qdot_r = qdot_d + lambda e_q contradicts e_s = edot_q + lambda e_q; here

    e_q = q - q_d,  qdot_r = qdot_d - lambda e_q,  qddot_r = qddot_d - lambda edot_q,
    e_s = qdot - qdot_r = edot_q + lambda e_q.
"""

from __future__ import annotations

import math
import time
from time import perf_counter as _clock

import numba
import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from drakeft.dynamics import check_regressor_and_base
from drakeft.online import controllers as _online
from drakeft.online.controllers import (
    DISCRETIZATIONS,
    LEAKAGE_STEPS,
    ROBUST_TERMS,
    _ft_control_step,
)
from drakeft.online.controllers import leakage_step_kernel as _leakage_step
from drakeft.online.controllers import sliding_errors as _errors
from drakeft.online.dynamic_estimators import CompositeEstimator

__all__ = [
    "AdaptiveFiniteTimeController",
    "SlotineLiController",
    "Na2015Controller",
    "PidBaseline",
    "CompositeAdaptiveController",
    "JointTermFeedforward",
    "robust_term",
    "DISCRETIZATIONS",
    "LEAKAGE_STEPS",
    "ROBUST_TERMS",
]

#: Sign of the leakage of (29) used by AdaptiveFiniteTimeController, read at
#: every update: +1 pulls Phi_hat toward Q B_c (derived from Appendix B). The
#: printed sign of (29) is -1; it pushes Phi_hat away (tests set it to -1 to
#: check that they would catch it).
LEAKAGE_SIGN = _online.LEAKAGE_SIGN

#: Sign of the tracking term S_r^T e_s in CompositeAdaptiveController's law,
#: read at every update: +1 is Slotine and Li's (Phi_hat_dot = -P (S_r^T e_s +
#: ...)). Tests set it to -1 to check that they would catch a flipped sign.
TRACKING_TERM_SIGN = 1.0


def _positive_vector(name: str, value, n: int, allow_zero: bool = False) -> np.ndarray:
    if np.iscomplexobj(value):
        raise ValueError(f"{name} must be real, got a complex array")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be numbers, got {str(value)[:80]}") from None
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise ValueError(
            f"{name} must have {n} entries, got shape {arr.shape}: {value}"
        )
    ok = arr >= 0 if allow_zero else arr > 0
    if not np.all(np.isfinite(arr)) or not np.all(ok):
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} must be finite and {bound}, got {arr.tolist()}")
    return arr


def _positive_scalar(name: str, value, allow_zero: bool = False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} must be finite and {bound}, got {value!r}")
    return v


_ROBUST_CODE = {"none": 0, "sign": 1, "boundary_layer": 2}


@numba.njit(cache=True)
def _torque(K1, e_s, S, phi, K2, code, eps, out):  # pragma: no cover
    """out = -K1 e_s + S phi + tau_r (robust term by code, see robust_term)."""
    n, p = S.shape
    norm = 0.0
    for i in range(n):
        norm += e_s[i] * e_s[i]
    norm = math.sqrt(norm)
    if code == 1:
        scale = 1.0 / norm if norm > 0.0 else 0.0
    elif code == 2:
        scale = 1.0 / max(norm, eps)
    else:
        scale = 0.0
    for i in range(n):
        s = 0.0
        for j in range(p):
            s += S[i, j] * phi[j]
        out[i] = -K1[i] * e_s[i] + s - K2[i] * e_s[i] * scale


def _all_columns(S):
    return np.arange(S.shape[1], dtype=np.intp)


def _leakage_implicit(phi, S, e_s, qb, c):
    out = np.empty(phi.shape[0])
    _leakage_step(phi, S, _all_columns(S), e_s, qb, c, True, LEAKAGE_SIGN, out)
    return out


def _leakage_explicit(phi, S, e_s, qb, c):
    out = np.empty(phi.shape[0])
    _leakage_step(phi, S, _all_columns(S), e_s, qb, c, False, LEAKAGE_SIGN, out)
    return out


def _readonly(a):
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


def _warm_up_kernels(n: int, p: int) -> None:
    """Compiles (or loads from numba's cache) the kernels for the argument types
    the update sees (state vectors from Drake are read-only), so that the first
    control step does not pay for it inside a timed simulation."""
    z, S = np.zeros(n), np.zeros((n, 10 * n))
    cols = np.arange(p, dtype=np.intp)
    for phi in (np.zeros(p), _readonly(np.zeros(p))):
        _leakage_step(phi, S, cols, z, np.zeros(p), 1e-3, True, 1.0, np.empty(p))
        _torque(z, z, S[:, :p].copy(), phi, z, 2, 1.0, np.empty(n))
    _errors(z, z, z, z, z, 1.0, np.empty(n), np.empty(n), np.empty(n))


def robust_term(e_s, K2, form: str, boundary_layer: float = 0.0) -> np.ndarray:
    """The robust term tau_r of eq. (27) (N m).

    - ``"sign"``: the literal tau_r = -K2 e_s/||e_s|| (0 at e_s = 0).
    - ``"boundary_layer"``: tau_r = -K2 e_s / max(||e_s||, epsilon), equal to the
      literal term outside the layer ||e_s|| <= epsilon and linear (a damping of
      K2/epsilon) inside it, so a sampled loop does not chatter. epsilon is
      ``boundary_layer`` (rad/s); see drakeft.experiments.dynamic for how it is
      sized from the control period.
    - ``"none"``: tau_r = 0.
    """
    if form == "none":
        return np.zeros_like(e_s)
    norm = math.sqrt(float(e_s @ e_s))
    if form == "sign":
        return -K2 * e_s / norm if norm > 0.0 else np.zeros_like(e_s)
    if form == "boundary_layer":
        return -K2 * e_s / max(norm, boundary_layer)
    raise ValueError(f"robust term must be one of {ROBUST_TERMS}, got {form!r}")


class _DiscreteJointController(LeafSystem):
    """Ports, state and the periodic update shared by all controllers here.

    ``timing`` accumulates the wall time (s) of the updates ("update", "calls")
    and of the regressor calls within them ("regressor"; None where the
    regressor runs inside the update's compiled kernel and is not timed apart).
    """

    def __init__(
        self,
        num_joints: int,
        num_parameters: int,
        time_step: float,
        initial_parameters=None,
        num_extra_state: int = 0,
        initial_extra_state=None,
    ):
        super().__init__()
        self._n = int(num_joints)
        self._p = int(num_parameters)
        if self._n < 1:
            raise ValueError(f"a controller needs >= 1 joint, got {self._n}")
        self._h = _positive_scalar("time_step", time_step)
        n, p = self._n, self._p
        if initial_parameters is None:
            phi0 = np.zeros(p)
        else:
            if np.iscomplexobj(initial_parameters):
                raise ValueError("initial_parameters must be real, got complex")
            phi0 = np.asarray(initial_parameters, dtype=float)
            if phi0.shape != (p,) or not np.all(np.isfinite(phi0)):
                raise ValueError(
                    f"initial_parameters must be {p} finite numbers, got shape "
                    f"{phi0.shape}"
                )
        self.timing = {"regressor": 0.0, "update": 0.0, "calls": 0}
        self._estimated_state = self.DeclareVectorInputPort(
            "estimated_state", BasicVector(2 * n)
        )
        self._desired_state = self.DeclareVectorInputPort(
            "desired_state", BasicVector(2 * n)
        )
        self._desired_acceleration = self.DeclareVectorInputPort(
            "desired_acceleration", BasicVector(n)
        )
        self._estimator = self.DeclareVectorInputPort(
            "estimator", BasicVector(self._estimator_size())
        )
        self._tau_index = self.DeclareDiscreteState(n)
        self._phi_index = self.DeclareDiscreteState(phi0)
        if initial_extra_state is not None:
            self._extra_index = self.DeclareDiscreteState(
                np.asarray(initial_extra_state, dtype=float)
            )
        else:
            self._extra_index = (
                self.DeclareDiscreteState(num_extra_state) if num_extra_state else None
            )
        self.DeclarePeriodicDiscreteUpdateEvent(
            period_sec=self._h, offset_sec=0.0, update=self._update
        )
        self._actuation = self.DeclareStateOutputPort("actuation", self._tau_index)
        self._estimated_parameters = self.DeclareStateOutputPort(
            "estimated_parameters", self._phi_index
        )

    def _estimator_size(self) -> int:
        return self._p

    @property
    def num_parameters(self) -> int:
        return self._p

    @property
    def time_step(self) -> float:
        return self._h

    def get_input_port_estimated_state(self):
        return self._estimated_state

    def get_input_port_desired_state(self):
        return self._desired_state

    def get_input_port_desired_acceleration(self):
        return self._desired_acceleration

    def get_input_port_estimator(self):
        return self._estimator

    def get_output_port_actuation(self):
        return self._actuation

    def get_output_port_estimated_parameters(self):
        return self._estimated_parameters

    def _update(self, context, discrete_state):
        t0 = time.perf_counter()
        n = self._n
        x = self._estimated_state.Eval(context)
        xd = self._desired_state.Eval(context)
        qdd_d = self._desired_acceleration.Eval(context)
        # discrete_state holds the current values on entry (Drake copies them).
        phi = discrete_state.get_mutable_value(self._phi_index)
        extra = (
            discrete_state.get_mutable_value(self._extra_index)
            if self._extra_index is not None
            else None
        )
        tau, phi_next, extra_next = self._step(
            context, x[:n], x[n:], xd[:n], xd[n:], qdd_d, phi, extra
        )  # slices of 1-D float64 arrays: contiguous
        discrete_state.get_mutable_value(self._tau_index)[:] = tau
        phi[:] = phi_next
        if extra is not None:
            extra[:] = extra_next
        self.timing["update"] += time.perf_counter() - t0
        self.timing["calls"] += 1

    def _step(self, context, q, v, q_d, v_d, qdd_d, phi, extra):
        raise NotImplementedError


class _RegressorController(_DiscreteJointController):
    """tau = -K1 e_s + S_r(qddot_r, qdot_r, qdot, q) Phi_hat + tau_r (eq. 27)."""

    def __init__(
        self,
        regressor,
        base_parameters,
        *,
        K1,
        K2,
        lambda_,
        time_step,
        robust: str,
        boundary_layer: float,
        initial_parameters=None,
        num_extra_state: int = 0,
        initial_extra_state=None,
    ):
        check_regressor_and_base(regressor, base_parameters)
        n = int(regressor.num_joints)
        p = int(base_parameters.num_base) if base_parameters is not None else 10 * n
        self._regressor = regressor
        self._base = base_parameters
        self._columns = (
            np.asarray(base_parameters.column_indices, dtype=np.intp)
            if base_parameters is not None
            else None
        )
        self._S_full = np.empty((n, 10 * n))
        self._cols = (
            self._columns if self._columns is not None else np.arange(10 * n)
        ).astype(np.intp)
        self._buf = np.empty((3, n))
        self._K1 = _positive_vector("K1", K1, n)
        self._K2 = _positive_vector("K2", K2, n, allow_zero=True)
        self._lambda = _positive_scalar("lambda", lambda_)
        if robust not in ROBUST_TERMS:
            raise ValueError(
                f"robust term must be one of {ROBUST_TERMS}, got {robust!r}"
            )
        self._robust = robust
        self._boundary_layer = (
            _positive_scalar("boundary_layer", boundary_layer)
            if robust == "boundary_layer"
            else float(boundary_layer)
        )
        super().__init__(
            n, p, time_step, initial_parameters, num_extra_state, initial_extra_state
        )
        _warm_up_kernels(n, p)

    def errors(self, q, v, q_d, v_d, qdd_d):
        """Returns (e_q, qdot_r, qddot_r, e_s) of eq. (25), corrected sign."""
        n = self._n
        v_r, vdot_r, e_s = np.empty(n), np.empty(n), np.empty(n)
        _errors(
            *(np.ascontiguousarray(x, dtype=float) for x in (q, v, q_d, v_d, qdd_d)),
            self._lambda,
            v_r,
            vdot_r,
            e_s,
        )
        return np.asarray(q) - np.asarray(q_d), v_r, vdot_r, e_s

    def slotine_li_regressor(self, q, v, v_r, vdot_r) -> np.ndarray:
        """S_r(qddot_r, qdot_r, qdot, q) (N x P) in this controller's parameters."""
        t1 = time.perf_counter()
        S = self._regressor.slotine_li_unchecked(
            np.ascontiguousarray(q, dtype=float),
            np.ascontiguousarray(v, dtype=float),
            np.ascontiguousarray(v_r, dtype=float),
            np.ascontiguousarray(vdot_r, dtype=float),
            self._S_full,
        )
        self.timing["regressor"] += time.perf_counter() - t1
        if self._columns is not None:
            return np.ascontiguousarray(S[:, self._columns])
        return S.copy()

    def _step(self, context, q, v, q_d, v_d, qdd_d, phi, extra):
        _, v_r, vdot_r, e_s = self.errors(q, v, q_d, v_d, qdd_d)
        S_r = self.slotine_li_regressor(q, v, v_r, vdot_r)
        phi_next, extra_next = self._law(context, S_r, e_s, phi, extra)
        tau = np.empty(self._n)
        _torque(
            self._K1,
            e_s,
            S_r,
            np.ascontiguousarray(phi_next),
            self._K2,
            _ROBUST_CODE[self._robust],
            self._boundary_layer,
            tau,
        )
        return tau, phi_next, extra_next

    def _law(self, context, S_r, e_s, phi, extra):
        raise NotImplementedError


class AdaptiveFiniteTimeController(_DiscreteJointController):
    r"""The adaptive finite-time controller (27) with the FT adaptation law (29).

        tau = -K1 e_s + S_r(qddot_r, qdot_r, qdot, q) Phi_hat_r + tau_r,   (27)
        tau_r = -K2 e_s / ||e_s||  (or its boundary-layer form),
        Phi_hat_r_dot = -Gamma_d (S_r^T e_s + (Phi_hat_r - QB)/||Phi_hat_r - QB||),
                                                                           (29)

    with the leakage sign that pulls Phi_hat_r toward Q B_c (Appendix B: the
    printed sign pushes it away). The law is the Drake-free
    ``drakeft.online.AdaptiveFiniteTimeController`` (one implementation, one
    compiled kernel for (25), S_r, (29), (27)); this block keeps Phi_hat and tau
    in its Context's discrete state and runs that kernel on them in place at
    every period ``time_step``. See drakeft.online.controllers for the two
    discretizations:

    - ``"explicit"`` (default): Phi_k+1 = prox_QB(Phi_k - h Gamma_d S_r^T e_s),
      tau_k = -K1 e_s + S_r Phi_k+1 + tau_r(e_s); the leakage step is
      drakeft.laws.leakage_step_implicit (chattering-free; Phi_hat reaches
      Q B_c exactly once the gradient term vanishes) or, for comparison,
      leakage_step_explicit. Stable on Baxter with the paper's gains at 2 kHz,
      not at 1 kHz.
    - ``"sample_rate_aware"``: the damping, the robust term's linear part and
      the gradient term act on the predicted next sliding error
      e_p = (M_hat + h D + h^2 Gamma_d S_r S_r^T)^-1 M_hat e_s, with
      M_hat = M(q; Q B_c) + mu h diag(K1) (stable-PD style); the limit
      h -> 0 is the continuous law.

    With ``base_parameters=None`` it runs on the full 10 N inertial parameters
    (the ablation without model reduction).

    .. pydrake_system::

        name: AdaptiveFiniteTimeController
        input_ports:
        - estimated_state
        - desired_state
        - desired_acceleration
        - estimator
        output_ports:
        - actuation
        - estimated_parameters

    Args:
        regressor: drakeft.dynamics.InertialRegressor (``slotine_li``).
        base_parameters: drakeft.dynamics.BaseParameters, or None (full model).
        K1: damping gains (N m s/rad), N positive numbers (or one).
        K2: robust-term gains (N m), N numbers >= 0.
        adaptation_gain: Gamma_d (parameter units per second), > 0.
        lambda_: lambda of (25) (1/s), > 0.
        time_step: control period h (s), > 0.
        robust: "boundary_layer" (default), "sign" (literal) or "none".
        boundary_layer: epsilon (rad/s) of the boundary-layer robust term.
        leakage: "implicit" (default) or "explicit" discretization of (29).
        discretization: "explicit" (default) or "sample_rate_aware".
        inertia_floor: mu of the inertia floor (sample-rate-aware only), >= 0.
        nominal_parameters: fixed parameters for M_hat (sample-rate-aware only;
            None: the ``estimator`` input Q B_c).
        initial_parameters: Phi_hat_r(0); zeros by default (Section V-B).
    """

    def __init__(
        self,
        regressor,
        base_parameters=None,
        *,
        K1,
        K2,
        adaptation_gain: float,
        lambda_: float,
        time_step: float = 1e-3,
        robust: str = "boundary_layer",
        boundary_layer: float = 1.0,
        leakage: str = "implicit",
        discretization: str = "explicit",
        inertia_floor: float = 0.5,
        nominal_parameters=None,
        initial_parameters=None,
    ):
        law = _online.AdaptiveFiniteTimeController(
            regressor,
            base_parameters,
            K1=K1,
            K2=K2,
            adaptation_gain=adaptation_gain,
            lambda_=lambda_,
            time_step=time_step,
            robust=robust,
            boundary_layer=boundary_layer,
            leakage=leakage,
            discretization=discretization,
            inertia_floor=inertia_floor,
            nominal_parameters=nominal_parameters,
            initial_parameters=initial_parameters,
        )
        self._law = law
        super().__init__(
            law.num_joints, law.num_parameters, time_step, law.initial_parameters
        )
        self.timing["regressor"] = None  # inside the kernel, not timed apart
        # LEAKAGE_SIGN read now: tests patch it before building a block.
        self._constants = law.kernel_constants(self._h, LEAKAGE_SIGN)

    @property
    def law(self):
        """The drakeft.online.AdaptiveFiniteTimeController this block runs."""
        return self._law

    def _update(self, context, discrete_state):
        # The whole step in one kernel (eqs. 25, 27, 29), on the discrete state
        # in place: Drake initializes discrete_state to the current values, so it
        # holds Phi_hat_k on entry. Each input is read once. The law's constant
        # arguments are bound once (self._constants): this runs every step.
        t0 = _clock()
        x = self._estimated_state.Eval(context)
        xd = self._desired_state.Eval(context)
        qdd_d = self._desired_acceleration.Eval(context)
        code = _ft_control_step(
            x,
            xd,
            qdd_d,
            self._estimator.Eval(context),
            *self._constants,
            discrete_state.get_mutable_value(self._phi_index),
            discrete_state.get_mutable_value(self._tau_index),
        )
        if code:
            if code > 0:
                self._law._raise_not_finite(code, x, xd, qdd_d)
            self._law.floor_fallbacks += 1
        timing = self.timing
        timing["update"] += _clock() - t0
        timing["calls"] += 1


class SlotineLiController(_RegressorController):
    r"""The classical Slotine-Li adaptive controller (the gradient-law baseline).

        tau = -K1 e_s + S_r(qddot_r, qdot_r, qdot, q) Phi_hat_r + tau_r,
        Phi_hat_r_dot = -Gamma S_r^T e_s,

    discretized by explicit Euler. The ``estimator`` input is present for port
    compatibility and unused.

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
        boundary_layer: float = 1.0,
        initial_parameters=None,
    ):
        self._gamma = _positive_scalar("adaptation_gain (Gamma)", adaptation_gain)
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

    def _law(self, context, S_r, e_s, phi, extra):
        return phi - (self._h * self._gamma) * (S_r.T @ e_s), None


class Na2015Controller(_RegressorController):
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

    Unlike the other controllers, its ``estimator`` input is [vec(U_c); B_c]
    (the estimator's ``information_matrix`` and ``information_vector`` outputs
    stacked), of size P (P + 1).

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
        error_gain: float,
        lambda_: float,
        time_step: float = 1e-3,
        robust: str = "none",
        boundary_layer: float = 1.0,
        initial_parameters=None,
    ):
        self._gamma = _positive_scalar("adaptation_gain (Gamma)", adaptation_gain)
        self._kappa = _positive_scalar("error_gain (kappa)", error_gain)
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
        self._eye = np.eye(self._p)

    def _estimator_size(self) -> int:
        return self._p * (self._p + 1)

    def _law(self, context, S_r, e_s, phi, extra):
        p = self._p
        info = self._estimator.Eval(context)
        U = info[: p * p].reshape(p, p)
        B = info[p * p :]
        c = self._h * self._gamma
        rhs = phi - c * (S_r.T @ e_s) + (c * self._kappa) * B
        return np.linalg.solve(self._eye + (c * self._kappa) * U, rhs), None


class PidBaseline(_DiscreteJointController):
    r"""A discrete PID joint controller (the paper's PID baseline).

        tau = -Kp e_q - Ki int e_q dt - Kd edot_q,   e_q = q - q_d,

    with the integral accumulated by the rectangle rule at the control period.
    It has no model; its ``estimated_parameters`` output is empty and its
    ``estimator`` input (size 0) is unused.

    .. pydrake_system::

        name: PidBaseline
        input_ports:
        - estimated_state
        - desired_state
        - desired_acceleration
        - estimator
        output_ports:
        - actuation
        - estimated_parameters

    Args:
        kp: proportional gains (N m/rad), > 0.
        ki: integral gains (N m/(rad s)), >= 0.
        kd: derivative gains (N m s/rad), > 0.
        time_step: h (s), > 0.
    """

    def __init__(self, *, kp, ki, kd, time_step: float = 1e-3):
        kp = np.atleast_1d(_positive_vector("kp", kp, np.size(kp)))
        n = kp.shape[0]
        if kp.ndim != 1 or n < 1:
            raise ValueError(f"kp must list >= 1 joint's gain, got shape {kp.shape}")
        self._kp = _positive_vector("kp", kp, n)
        self._ki = _positive_vector("ki", ki, n, allow_zero=True)
        self._kd = _positive_vector("kd", kd, n)
        super().__init__(n, 0, time_step, None, num_extra_state=n)

    def _estimator_size(self) -> int:
        return 0

    def _step(self, context, q, v, q_d, v_d, qdd_d, phi, integral):
        e_q = q - q_d
        tau = -self._kp * e_q - self._ki * integral - self._kd * (v - v_d)
        return tau, phi, integral + self._h * e_q


class CompositeAdaptiveController(_RegressorController):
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
    ``drakeft.online.CompositeEstimator.step_composite`` (one implementation):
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
        initial_parameters: Phi_hat_r(0); zeros by default.
    """

    def __init__(
        self,
        regressor,
        base_parameters=None,
        *,
        K1,
        K2=0.0,
        lambda_: float,
        forgetting: float = 5.0,
        initial_gain: float = 100.0,
        max_trace: float | None = None,
        prediction_weight: float = 100.0,
        time_step: float = 1e-3,
        robust: str = "none",
        boundary_layer: float = 1.0,
        initial_parameters=None,
    ):
        check_regressor_and_base(regressor, base_parameters)
        n = int(regressor.num_joints)
        p = int(base_parameters.num_base) if base_parameters is not None else 10 * n
        if initial_parameters is not None and np.iscomplexobj(initial_parameters):
            raise ValueError("initial_parameters must be real, got complex")
        self._weight = _positive_scalar("prediction_weight", prediction_weight)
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
            initial_parameters=initial_parameters,
            initial_extra_state=self._estimator_law.initial_state(),
        )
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
        self._S_r = np.empty((n, p))
        self._drive = np.empty(p)
        self._S_weighted = np.empty((n, p))
        self._y_weighted = np.empty(n)
        # compile (or load from numba's cache) now, not in the first update
        law = self._estimator_law
        law.step_composite(
            law.initial_state(), self._h, np.zeros((n, p)), np.zeros(n), np.zeros(p)
        )

    @property
    def law(self):
        """The drakeft.online.CompositeEstimator whose step this block runs."""
        return self._estimator_law

    def get_input_port_regressor(self):
        return self._measurement_regressor

    def get_input_port_torque(self):
        return self._measurement_torque

    def get_output_port_rejected_count(self):
        return self._rejected

    def gain_matrix(self, context) -> np.ndarray:
        """P (P x P) held in ``context`` (a copy)."""
        x = context.get_discrete_state(self._extra_index).CopyToVector()
        return self._estimator_law.gain_matrix(x).copy()

    def _update(self, context, discrete_state):
        # One pass over preallocated buffers (no allocation per step): eq. (25),
        # S_r, the composite step (drakeft.online.CompositeEstimator) on the
        # estimator state in place, then (27) with Phi_hat_k+1. Drake
        # initializes discrete_state to the current values.
        t0 = time.perf_counter()
        n, p = self._n, self._p
        x = self._estimated_state.Eval(context)
        xd = self._desired_state.Eval(context)
        qdd_d = self._desired_acceleration.Eval(context)
        S = self._measurement_regressor.Eval(context).reshape(n, p)
        y = self._measurement_torque.Eval(context)
        phi = discrete_state.get_mutable_value(self._phi_index)
        state = discrete_state.get_mutable_value(self._extra_index)
        v_r, vdot_r, e_s = self._buf
        _errors(x[:n], x[n:], xd[:n], xd[n:], qdd_d, self._lambda, v_r, vdot_r, e_s)
        t1 = time.perf_counter()
        S_full = self._regressor.slotine_li_unchecked(
            x[:n], x[n:], v_r, vdot_r, self._S_full
        )
        S_r = np.take(S_full, self._cols, axis=1, out=self._S_r)
        self.timing["regressor"] += time.perf_counter() - t1
        drive = np.dot(e_s, S_r, out=self._drive)  # S_r^T e_s
        if TRACKING_TERM_SIGN != 1.0:
            drive *= TRACKING_TERM_SIGN
        if self._weight != 1.0:  # R = r I: the law on (sqrt(r) S, sqrt(r) y)
            S = np.multiply(S, self._sqrt_weight, out=self._S_weighted)
            y = np.multiply(y, self._sqrt_weight, out=self._y_weighted)
        state[:p] = phi  # Phi_hat lives in both; the controller's is the truth
        self._estimator_law.step_composite(state, self._h, S, y, drive)
        phi[:] = state[:p]
        _torque(
            self._K1,
            e_s,
            S_r,
            phi,
            self._K2,
            _ROBUST_CODE[self._robust],
            self._boundary_layer,
            discrete_state.get_mutable_value(self._tau_index),
        )
        self.timing["update"] += time.perf_counter() - t0
        self.timing["calls"] += 1


class JointTermFeedforward(LeafSystem):
    r"""The joint-term feedforward (27f) from the estimator's estimate.

        tau_f = f_v qdot_r + f_c phi(qdot_r) + f_o + I_a qddot_r,

    with the estimator's joint-term estimates (friction, armature) and phi the
    model's Coulomb smoothing; see drakeft.online.controllers.JointTermFeedforward
    for the law and the stability argument. Sampled like the controllers here:
    at every period ``time_step`` (offset 0, the controller's instants) it
    computes tau_f from the inputs and holds it in discrete state, so the sum
    with the controller's actuation is held over the same interval and the
    block has no direct feedthrough.

    .. pydrake_system::

        name: JointTermFeedforward
        input_ports:
        - estimated_state
        - desired_state
        - desired_acceleration
        - estimator
        output_ports:
        - actuation

    Args:
        model: the estimator's drakeft.dynamics.DynamicRegressor.
        base_parameters: its BaseParameters, or None.
        lambda_: lambda of (25) (1/s), > 0.
        time_step: control period h (s), > 0.
    """

    def __init__(self, model, base_parameters=None, *, lambda_, time_step=1e-3):
        super().__init__()
        law = _online.JointTermFeedforward(model, base_parameters, lambda_=lambda_)
        self._law = law
        n = law.num_joints
        self._n = n
        self._h = _positive_scalar("time_step", time_step)
        self._estimated_state = self.DeclareVectorInputPort(
            "estimated_state", BasicVector(2 * n)
        )
        self._desired_state = self.DeclareVectorInputPort(
            "desired_state", BasicVector(2 * n)
        )
        self._desired_acceleration = self.DeclareVectorInputPort(
            "desired_acceleration", BasicVector(n)
        )
        self._estimator = self.DeclareVectorInputPort(
            "estimator", BasicVector(law.num_estimate)
        )
        self._tau_index = self.DeclareDiscreteState(n)
        self.DeclarePeriodicDiscreteUpdateEvent(
            period_sec=self._h, offset_sec=0.0, update=self._update
        )
        self._actuation = self.DeclareStateOutputPort("actuation", self._tau_index)

    @property
    def law(self):
        return self._law

    @property
    def time_step(self) -> float:
        return self._h

    def get_input_port_estimated_state(self):
        return self._estimated_state

    def get_input_port_desired_state(self):
        return self._desired_state

    def get_input_port_desired_acceleration(self):
        return self._desired_acceleration

    def get_input_port_estimator(self):
        return self._estimator

    def get_output_port_actuation(self):
        return self._actuation

    def _update(self, context, discrete_state):
        n = self._n
        x = self._estimated_state.Eval(context)
        xd = self._desired_state.Eval(context)
        tau = self._law.torque(
            x[:n],
            x[n:],
            xd[:n],
            xd[n:],
            self._desired_acceleration.Eval(context),
            self._estimator.Eval(context),
        )
        discrete_state.get_mutable_value(self._tau_index)[:] = tau
