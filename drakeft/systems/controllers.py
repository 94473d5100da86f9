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

import numba
import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from drakeft.dynamics import check_regressor_and_base, slotine_li_kernel

__all__ = [
    "AdaptiveFiniteTimeController",
    "SlotineLiController",
    "Na2015Controller",
    "PidBaseline",
    "robust_term",
]

ROBUST_TERMS = ("sign", "boundary_layer", "none")
LEAKAGE_STEPS = ("implicit", "explicit")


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
def _errors(q, v, q_d, v_d, qdd_d, lam, v_r, vdot_r, e_s):  # pragma: no cover
    for i in range(q.shape[0]):
        e_q = q[i] - q_d[i]
        v_r[i] = v_d[i] - lam * e_q
        vdot_r[i] = qdd_d[i] - lam * (v[i] - v_d[i])
        e_s[i] = v[i] - v_r[i]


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


#: Sign of the leakage of (29) used by the controllers: +1 pulls Phi_hat toward
#: Q B_c (derived from Appendix B). The printed sign of (29) is -1; it pushes
#: Phi_hat away (tests set it to -1 to check that they would catch it).
LEAKAGE_SIGN = 1.0


@numba.njit(cache=True)
def _leakage_step(phi, S, cols, e_s, qb, c, implicit, sign, out):  # pragma: no cover
    """Numba port of drakeft.laws.leakage_step_{implicit,explicit}, with the drive
    S_r^T e_s formed in place from the columns ``cols`` of S (c = h Gamma_d).
    Tests check it against drakeft.laws."""
    n = S.shape[0]
    p = cols.shape[0]
    norm2 = 0.0
    for j in range(p):
        d = 0.0
        for i in range(n):
            d += S[i, cols[j]] * e_s[i]
        if implicit:
            out[j] = phi[j] - c * d - qb[j]  # y - QB
            norm2 += out[j] * out[j]
        else:
            out[j] = phi[j] - c * d
            norm2 += (phi[j] - qb[j]) ** 2
    norm = math.sqrt(norm2)
    if implicit:
        # Phi_k+1 = QB + max(0, 1 - c/||y - QB||) (y - QB)  (sign +1)
        if sign > 0.0:
            scale = 1.0 - c / norm if norm > c else 0.0
        else:
            scale = 1.0 + c / norm if norm > 0.0 else 1.0
        for j in range(p):
            out[j] = qb[j] + scale * out[j]
    elif norm > 0.0:
        for j in range(p):
            out[j] -= sign * (c / norm) * (phi[j] - qb[j])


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


@numba.njit(cache=True)
def _torque_columns(K1, e_s, S, cols, phi, K2, code, eps, out):  # pragma: no cover
    """out = -K1 e_s + S[:, cols] phi + tau_r (robust term by code)."""
    n = S.shape[0]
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
        for j in range(cols.shape[0]):
            s += S[i, cols[j]] * phi[j]
        out[i] = -K1[i] * e_s[i] + s - K2[i] * e_s[i] * scale


# Layout of AdaptiveFiniteTimeController's constant gain vector (N = joints).
_G_K1 = 0  # K1 at [0, N)
# K2 at [N, 2N), then the scalars below at 2N + offset
_G_LAMBDA, _G_C, _G_EPS, _G_ROBUST, _G_IMPLICIT = range(5)


@numba.njit(cache=True)
def _ft_control_step(
    x, xd, qdd_d, qb, gains, cols, sign, C, W, YW, S, phi, tau
):  # pragma: no cover
    """One control step of AdaptiveFiniteTimeController, in place.

    On entry phi is Phi_hat_k; on exit phi is Phi_hat_k+1 and tau is tau_k:

        e_q = q - q_d, qdot_r = qdot_d - lambda e_q, qddot_r = qddot_d - lambda edot_q,
        e_s = qdot - qdot_r                                            (25)
        S_r = S_r(qddot_r, qdot_r, qdot, q)[:, cols]                   (27)
        Phi_hat_k+1 = leakage step of (29) toward Q B_c (c = h Gamma_d)
        tau_k = -K1 e_s + S_r Phi_hat_k+1 + tau_r                      (27)

    x = [q; qdot], xd = [q_d; qdot_d], qb = Q B_c; gains holds K1, K2 and
    (lambda, h Gamma_d, epsilon, robust code, implicit) (see _G_*); C, W, YW are
    InertialRegressor.kernel_arguments() and S an (N, 10N) workspace. Returns 0,
    or slotine_li_kernel's code (argument k + 1 not finite: nothing written).
    """
    n = tau.shape[0]
    q, v = x[:n], x[n:]
    K1, K2 = gains[:n], gains[n : 2 * n]
    g = gains[2 * n :]
    v_r, vdot_r, e_s = np.empty(n), np.empty(n), np.empty(n)
    _errors(q, v, xd[:n], xd[n:], qdd_d, g[_G_LAMBDA], v_r, vdot_r, e_s)  # (25)
    code = slotine_li_kernel(q, v, v_r, vdot_r, C, S, W, YW)
    if code != 0:
        return code
    phi_next = np.empty(phi.shape[0])
    _leakage_step(
        phi, S, cols, e_s, qb, g[_G_C], g[_G_IMPLICIT] > 0.0, sign, phi_next
    )  # (29)
    phi[:] = phi_next
    _torque_columns(
        K1, e_s, S, cols, phi, K2, int(g[_G_ROBUST]), g[_G_EPS], tau
    )  # (27)
    return 0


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
        _torque_columns(z, z, S, cols, phi, z, 2, 1.0, np.empty(n))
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
        super().__init__(n, p, time_step, initial_parameters, num_extra_state)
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


class AdaptiveFiniteTimeController(_RegressorController):
    r"""The adaptive finite-time controller (27) with the FT adaptation law (29).

        tau = -K1 e_s + S_r(qddot_r, qdot_r, qdot, q) Phi_hat_r + tau_r,   (27)
        tau_r = -K2 e_s / ||e_s||  (or its boundary-layer form),
        Phi_hat_r_dot = -Gamma_d (S_r^T e_s + (Phi_hat_r - QB)/||Phi_hat_r - QB||),
                                                                           (29)

    with the leakage sign that pulls Phi_hat_r toward Q B_c (Appendix B: the
    printed sign pushes it away). The law is discretized with
    drakeft.laws.leakage_step_implicit (backward Euler on the set-valued
    leakage: chattering-free; Phi_hat reaches Q B_c exactly once the gradient
    term vanishes) or, for comparison, drakeft.laws.leakage_step_explicit
    (both run as a numba port, tested equal to drakeft.laws). The whole update
    (25), S_r, (29), (27) is one compiled kernel, ``_ft_control_step``, that
    writes Phi_hat and tau into the discrete state in place.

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
        initial_parameters=None,
    ):
        self._gamma = _positive_scalar("adaptation_gain (Gamma_d)", adaptation_gain)
        if leakage not in LEAKAGE_STEPS:
            raise ValueError(f"leakage must be one of {LEAKAGE_STEPS}, got {leakage!r}")
        self._leakage = leakage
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
        n = self._n
        self._gains = np.concatenate(
            [
                self._K1,
                self._K2,
                [
                    self._lambda,
                    self._h * self._gamma,
                    self._boundary_layer,
                    _ROBUST_CODE[self._robust],
                    1.0 if leakage == "implicit" else 0.0,
                ],
            ]
        )
        C, W, YW = regressor.kernel_arguments()
        self._kernel_data = (self._cols, C, W, YW, self._S_full)
        self.timing["regressor"] = None  # inside the kernel, not timed apart
        # Compile (or load from numba's cache) for the argument types of _update.
        cols, C, W, YW, S = self._kernel_data
        z = np.zeros(2 * n)
        phi, tau = np.zeros(self._p), np.empty(n)
        _ft_control_step(
            z,
            z,
            z[:n].copy(),
            phi,
            self._gains,
            cols,
            1.0,
            C,
            W,
            YW,
            S,
            phi.copy(),
            tau,
        )

    def _update(self, context, discrete_state):
        # The whole step in one kernel (_ft_control_step: eqs. 25, 27, 29), on
        # the discrete state in place: Drake initializes discrete_state to the
        # current values, so it holds Phi_hat_k on entry. Each input is read once.
        t0 = time.perf_counter()
        cols, C, W, YW, S = self._kernel_data
        code = _ft_control_step(
            self._estimated_state.Eval(context),
            self._desired_state.Eval(context),
            self._desired_acceleration.Eval(context),
            self._estimator.Eval(context),
            self._gains,
            cols,
            LEAKAGE_SIGN,
            C,
            W,
            YW,
            S,
            discrete_state.get_mutable_value(self._phi_index),
            discrete_state.get_mutable_value(self._tau_index),
        )
        if code != 0:
            self._raise_not_finite(code, context)
        timing = self.timing
        timing["update"] += time.perf_counter() - t0
        timing["calls"] += 1

    def _raise_not_finite(self, code, context):
        n = self._n
        x = self._estimated_state.Eval(context)
        v_r, vdot_r = self.errors(
            x[:n],
            x[n:],
            *np.split(self._desired_state.Eval(context), 2),
            self._desired_acceleration.Eval(context),
        )[1:3]
        name, value = (("q", x[:n]), ("v", x[n:]), ("v_r", v_r), ("vdot_r", vdot_r))[
            code - 1
        ]
        raise ValueError(f"{name} must be finite, got {value}")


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
