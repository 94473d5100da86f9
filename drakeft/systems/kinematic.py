"""Kinematic-parameter estimation blocks (paper Section III-A, eqs. 3 and 7-12).

Discrete-time or stateless blocks, wired as

    plant state --> KinematicRegressor --position_regressor--> KinematicFilter
    measured x --------------------------------------------->  KinematicFilter
    KinematicFilter --filtered_regressor, filtered_velocity--> estimator

where the estimator is a FiniteTimeKinematicEstimator (eq. 12) or the
GradientKinematicEstimator baseline (the paper's filtered-velocity form), or,
in the position form, without the filter:

    plant state --> KinematicRegressor --position_regressor--> estimator
    measured x ---------------------------measured_position--> estimator

with PositionKinematicEstimator (the law (12) on W and x - x0) or
KinematicRLSEstimator (either form). Every estimator has the same outputs
(estimated_parameters, excitation, residual_norm, rejected_count, information);
the position form's inputs are those of KinematicFilter, so it replaces the
filter and estimator pair.

Sampled-data scheme (why the filter takes the *position* regressor). With
x = W(q) theta + x0(q) (eq. 1-2, linear in the DH lengths) and R = dW/dt
(eq. 3), eq. (8)-(9) needs R_f theta = xdot_f, with xdot_f = (x - x_f)/l1.
In continuous time that holds if R and x are filtered by the same filter with
consistent initial conditions. In discrete time a sampled R is not the exact
derivative of the sampled W, so filtering R and x separately leaves a residual
T - D theta of order 1e-3 (NOTES.md), and the badly conditioned D turns it into
centimetres of parameter error. KinematicFilter therefore filters the augmented
position regressor W_a = [W, x0] and the measured x with one and the same exact
discrete filter and defines

    R_f,k := (W_k - W_f,k) / l1,   xdot_f,k := ((x_k - x0_k) - (x_f,k - x0_f,k)) / l1.

Since the filter is linear and theta is constant, x_f = W_f theta + x0_f holds
to rounding when x = W theta + x0, so R_f theta = xdot_f at every sample, and
then T = D theta to rounding. R_f,k - a R_f,k-1 = (W_k - W_k-1)/l1: this is eq.
(9) driven by the exact finite difference of W instead of the sampled R.

Layer: systems. Imports numerics (drakeft.kinematics, drakeft.laws) only.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from pydrake.systems.framework import BasicVector, EventStatus, LeafSystem

from drakeft import laws
from drakeft.kinematics import DHChain, JointFrameChain

__all__ = [
    "FORMS",
    "FiniteTimeKinematicEstimator",
    "GradientKinematicEstimator",
    "KinematicFilter",
    "KinematicRLSEstimator",
    "PositionKinematicEstimator",
    "KinematicRegressor",
]


def _positive(name: str, value) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a positive number, got {value!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be finite and > 0, got {value}")
    return value


def _positive_int(name: str, value) -> int:
    if isinstance(value, bool) or int(value) != value or value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


class KinematicRegressor(LeafSystem):
    r"""Evaluates the kinematic regressors of a chain at the joint state (eqs. 1-3).

        x = W(q) theta + x0(q),   xdot = R(q, qdot) theta + v0(q, qdot),

    with R = dW/dt (eq. 3) and theta the chain's unknowns: the DH lengths of a
    DHChain, or the identifiable combinations of joint-origin translations of a
    JointFrameChain (any URDF arm). Stateless, direct feedthrough from
    ``estimated_state``.

    .. pydrake_system::

        name: KinematicRegressor
        input_ports:
        - estimated_state
        output_ports:
        - position_regressor
        - velocity_regressor

    ``estimated_state`` is [q; qdot] (rad, rad/s): for a DHChain the chain's N
    joints; for a JointFrameChain the whole plant state (size nq + nv, as output
    by the MultibodyPlant), from which the chain's joints are taken by their
    plant indices (so a plant with two arms works). ``position_regressor`` is the
    augmented W_a = [W, x0] (3 x (h+1), row-major, m) so that x = W_a [theta; 1];
    ``velocity_regressor`` is R (3 x h, row-major, m/s per m).

    Args:
        chain: a DHChain or a JointFrameChain (h unknowns).
    """

    def __init__(self, chain: DHChain | JointFrameChain):
        super().__init__()
        if not isinstance(chain, DHChain | JointFrameChain):
            raise ValueError(
                "chain must be a DHChain or a JointFrameChain, got "
                f"{type(chain).__name__}"
            )
        self._chain = chain
        n = chain.num_joints
        h = chain.num_parameters
        self._n = n
        self._h = h
        if isinstance(chain, DHChain):
            size = 2 * n
            self._q_index = np.arange(n)
            self._v_index = np.arange(n, 2 * n)
        else:
            size = chain.num_plant_states
            index = chain.state_indices
            self._q_index = index[:n]
            self._v_index = index[n:]
        self._evaluate = chain.evaluate
        self._Wa = np.zeros((3, h + 1))
        self._estimated_state = self.DeclareVectorInputPort("estimated_state", size)
        self._position_regressor = self.DeclareVectorOutputPort(
            "position_regressor", BasicVector(3 * (h + 1)), self._calc_position
        )
        self._velocity_regressor = self.DeclareVectorOutputPort(
            "velocity_regressor", BasicVector(3 * h), self._calc_velocity
        )

    @property
    def chain(self) -> DHChain | JointFrameChain:
        return self._chain

    def get_input_port_estimated_state(self):
        return self._estimated_state

    def get_output_port_position_regressor(self):
        return self._position_regressor

    def get_output_port_velocity_regressor(self):
        return self._velocity_regressor

    def _calc_position(self, context, output):
        x = self._estimated_state.Eval(context)
        q = x[self._q_index]
        W, x0, _, _ = self._evaluate(q, q, False)
        Wa = self._Wa
        Wa[:, : self._h] = W
        Wa[:, self._h] = x0
        output.SetFromVector(Wa.ravel())

    def _calc_velocity(self, context, output):
        x = self._estimated_state.Eval(context)
        _, _, R, _ = self._evaluate(x[self._q_index], x[self._v_index], True)
        output.SetFromVector(R.ravel())


@njit(cache=True)
def _filter_kernel(internal, Wa, x, a, h, inv_l1, step):
    """One step of KinematicFilter.

    internal = [u_last; u_f] with u = [vec(W_a); x]. If step, first
    u_f <- a u_f + (1 - a) u_last and u_last <- [Wa; x]; a non-finite sample
    returns ok = False and leaves everything unchanged. Returns
    (ok, internal, R_f (3h), xdot_f (3)) with R_f = (W - W_f)/l1 and
    xdot_f = ((x - x_f) - (x0 - x0_f))/l1.
    """
    nw = 3 * (h + 1)
    nu = nw + 3
    Rf = np.empty(3 * h)
    xf = np.empty(3)
    out = internal.copy()
    if step:
        for i in range(nw):
            if not math.isfinite(Wa[i]):
                return False, internal, Rf, xf
        for i in range(3):
            if not math.isfinite(x[i]):
                return False, internal, Rf, xf
        b = 1.0 - a
        for i in range(nu):
            # u_f + (1 - a)(u_last - u_f): exact when u_last = u_f (arm at
            # rest), so R_f is exactly 0 rather than rounding noise that the
            # normalized law would follow at full speed.
            out[nu + i] = internal[nu + i] + b * (internal[i] - internal[nu + i])
        for i in range(nw):
            out[i] = Wa[i]
        for i in range(3):
            out[nw + i] = x[i]
    for r in range(3):
        for j in range(h):
            k = r * (h + 1) + j
            Rf[r * h + j] = (out[k] - out[nu + k]) * inv_l1
        k0 = r * (h + 1) + h
        xf[r] = ((out[nw + r] - out[nu + nw + r]) - (out[k0] - out[nu + k0])) * inv_l1
    return True, out, Rf, xf


class KinematicFilter(LeafSystem):
    r"""The first-order filters of eq. (9), discretized so that R_f theta = xdot_f.

    One exact zero-order-hold discretization of l1 ydot + y = u, with
    a = exp(-h / l1), filters the sample vector u_k = [vec(W_a,k); x_k]
    (augmented position regressor and measured position):

        u_f,k = a u_f,k-1 + (1 - a) u_k-1,       u_f,0 = u_0,

    i.e. the continuous filter's output at t_k for the held input. The outputs
    pair the latest sample with it:

        R_f,k = (W_k - W_f,k) / l1,
        xdot_f,k = ((x_k - x_f,k) - (x0_k - x0_f,k)) / l1,

    so R_f theta = xdot_f holds to rounding for x = W theta + x0 (see the module
    docstring), and R_f,0 = 0, x_f(0) = x(0) as eq. (9) needs for R_f theta =
    (x - x_f)/l1 to hold from t = 0. (Eq. (9) as printed sets x_f(0) = 0, which
    injects |x(0)|/l1 of spurious velocity; ``zero_initial_position=True``
    reproduces that for comparison.)

    The state is set from the inputs by an initialization event, then updated
    every ``time_step``. The outputs are discrete state groups (no direct
    feedthrough, no Python on output evaluation). A sample with a non-finite
    entry is rejected: the state is held for that step and ``rejected_count``
    is incremented.

    .. pydrake_system::

        name: KinematicFilter
        input_ports:
        - position_regressor
        - measured_position
        output_ports:
        - filtered_regressor
        - filtered_velocity
        - rejected_count

    Units: ``position_regressor`` as KinematicRegressor (m),
    ``measured_position`` x (m), ``filtered_regressor`` R_f (3 x h row-major,
    1/s), ``filtered_velocity`` xdot_f (m/s).

    Args:
        num_parameters: h, the number of unknown lengths.
        time_constant: l1 (s), > 0.
        time_step: sample period h (s), > 0.
        zero_initial_position: if True, start x_f at 0 as eq. (9) prints (wrong;
            for comparison only).
    """

    def __init__(
        self,
        num_parameters: int,
        time_constant: float,
        time_step: float = 1e-3,
        zero_initial_position: bool = False,
    ):
        super().__init__()
        h = _positive_int("num_parameters", num_parameters)
        self._l1 = _positive("time_constant", time_constant)
        self._time_step = _positive("time_step", time_step)
        self._a = math.exp(-self._time_step / self._l1)
        self._inv_l1 = 1.0 / self._l1
        self._h = h
        self._nw = 3 * (h + 1)
        self._nu = self._nw + 3
        self._zero_x = bool(zero_initial_position)
        self._position_regressor = self.DeclareVectorInputPort(
            "position_regressor", self._nw
        )
        self._measured_position = self.DeclareVectorInputPort("measured_position", 3)
        # Discrete state groups: 0 R_f, 1 xdot_f, 2 rejected count,
        # 3 internal [u_last (nu); u_f (nu)].
        self._g_Rf = self.DeclareDiscreteState(3 * h)
        self._g_xf = self.DeclareDiscreteState(3)
        self._g_count = self.DeclareDiscreteState(1)
        self._g_internal = self.DeclareDiscreteState(2 * self._nu)
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)
        self.DeclarePeriodicDiscreteUpdateEvent(self._time_step, 0.0, self._update)
        self._filtered_regressor = self.DeclareStateOutputPort(
            "filtered_regressor", self._g_Rf
        )
        self._filtered_velocity = self.DeclareStateOutputPort(
            "filtered_velocity", self._g_xf
        )
        self._rejected = self.DeclareStateOutputPort("rejected_count", self._g_count)

    @property
    def time_step(self) -> float:
        return self._time_step

    @property
    def time_constant(self) -> float:
        return self._l1

    def get_input_port_position_regressor(self):
        return self._position_regressor

    def get_input_port_measured_position(self):
        return self._measured_position

    def get_output_port_filtered_regressor(self):
        return self._filtered_regressor

    def get_output_port_filtered_velocity(self):
        return self._filtered_velocity

    def get_output_port_rejected_count(self):
        return self._rejected

    # ---------------------------------------------------------------- events
    def _write(self, discrete_state, internal, Rf, xf):
        discrete_state.get_mutable_vector(self._g_Rf).SetFromVector(Rf)
        discrete_state.get_mutable_vector(self._g_xf).SetFromVector(xf)
        discrete_state.get_mutable_vector(self._g_internal).SetFromVector(internal)

    def _initialize(self, context, discrete_state):
        Wa = self._position_regressor.Eval(context)
        x = self._measured_position.Eval(context)
        nu = self._nu
        internal = np.zeros(2 * nu)
        finite = bool(np.all(np.isfinite(Wa)) and np.all(np.isfinite(x)))
        if finite:
            internal[: self._nw] = Wa
            internal[self._nw : nu] = x
            internal[nu:] = internal[:nu]
            if self._zero_x:
                internal[nu + self._nw :] = 0.0
        discrete_state.get_mutable_vector(self._g_count).SetAtIndex(
            0, 0.0 if finite else 1.0
        )
        _, internal, Rf, xf = _filter_kernel(
            internal, Wa, x, self._a, self._h, 1.0 / self._l1, False
        )
        self._write(discrete_state, internal, Rf, xf)
        return EventStatus.Succeeded()

    def _update(self, context, discrete_state):
        ok, internal, Rf, xf = _filter_kernel(
            context.get_discrete_state(self._g_internal).value(),
            self._position_regressor.Eval(context),
            self._measured_position.Eval(context),
            self._a,
            self._h,
            self._inv_l1,
            True,
        )
        if ok:
            self._write(discrete_state, internal, Rf, xf)
        else:
            count = context.get_discrete_state(self._g_count).GetAtIndex(0)
            discrete_state.get_mutable_vector(self._g_count).SetAtIndex(0, count + 1.0)
        return EventStatus.Succeeded()


@njit(cache=True)
def _accumulate(D, T, Rf, y, decay, weight):
    """D <- decay D + weight Rf^T Rf, T <- decay T + weight Rf^T y (eq. 10)."""
    m, h = Rf.shape
    D2 = np.empty((h, h))
    T2 = np.empty(h)
    for i in range(h):
        acc = 0.0
        for r in range(m):
            acc += Rf[r, i] * y[r]
        T2[i] = decay * T[i] + weight * acc
        for j in range(i, h):
            acc = 0.0
            for r in range(m):
                acc += Rf[r, i] * Rf[r, j]
            v = decay * D[i, j] + weight * acc
            D2[i, j] = v
            D2[j, i] = v
    return D2, T2


#: Laws of the estimator kernel.
_LAW_FT_IMPLICIT = 0
_LAW_FT_EXPLICIT = 1
_LAW_GRADIENT = 2


@njit(cache=True)
def _estimator_update(theta, info, Rf_flat, y, decay, weight, c, law, sign):
    """One step of an estimator: eq. (10), then the law. Returns
    (ok, theta, info, lambda_min(D), ||T - D theta||).

    info = [vec(D) row-major; T]. ``sign`` = +1 is the converging law; -1
    reverses the step (used by tests to show the sign matters).
    """
    h = theta.shape[0]
    m = y.shape[0]
    for i in range(Rf_flat.shape[0]):
        if not math.isfinite(Rf_flat[i]):
            return False, theta, info, 0.0, 0.0
    for i in range(m):
        if not math.isfinite(y[i]):
            return False, theta, info, 0.0, 0.0
    Rf = Rf_flat.reshape((m, h))
    D = info[: h * h].reshape((h, h))
    T = info[h * h :]
    D2, T2 = _accumulate(D, T, Rf, y, decay, weight)
    lam, V = laws.symmetric_eigh(D2)
    if law == _LAW_FT_IMPLICIT:
        new = laws._kinematic_step_implicit(theta, D2, T2, c, lam, V)
    elif law == _LAW_FT_EXPLICIT:
        P = T2 - laws._matvec(D2, theta)
        norm = math.sqrt(np.sum(P * P))
        if norm > 0.0:
            new = theta + (c / norm) * P
        else:
            new = theta.copy()
    else:
        new = laws._gradient_step_implicit(theta, Rf, y, c)
    if sign != 1.0:
        new = theta + sign * (new - theta)
    P = T2 - laws._matvec(D2, new)
    out = np.empty(h * h + h)
    out[: h * h] = D2.ravel()
    out[h * h :] = T2
    return True, new, out, lam[0], math.sqrt(np.sum(P * P))


#: Measurement forms of the kinematic estimators (their input ports).
FORMS = ("filtered", "position")


@njit(cache=True)
def _position_measurement(Wa, x, h):
    """(vec(W) (3h), y = x - x0 (3)) from W_a = [W, x0] (row-major 3 x (h+1))."""
    W = np.empty(3 * h)
    y = np.empty(3)
    for r in range(3):
        for j in range(h):
            W[r * h + j] = Wa[r * (h + 1) + j]
        y[r] = x[r] - Wa[r * (h + 1) + h]
    return W, y


class _KinematicEstimatorBase(LeafSystem):
    """Shared ports, state and checks of the kinematic estimators.

    ``form`` chooses the measurement y = S theta they are driven by, and so their
    input ports (the outputs are the same for every estimator):

    - "filtered": S = R_f, y = xdot_f (eq. 9), inputs ``filtered_regressor``
      (3h) and ``filtered_velocity`` (3) from a KinematicFilter;
    - "position": S = W(q), y = x - x0(q), inputs ``position_regressor``
      (W_a = [W, x0], 3(h+1), straight from a KinematicRegressor) and
      ``measured_position`` (3): the same two inputs as KinematicFilter, so a
      position-form estimator replaces the filter and estimator pair.
    """

    _law = _LAW_FT_IMPLICIT

    def __init__(
        self,
        num_parameters: int,
        gain: float,
        forgetting: float,
        time_step: float,
        initial_estimate,
        form: str = "filtered",
        extra_state: int = 0,
    ):
        super().__init__()
        h = _positive_int("num_parameters", num_parameters)
        if form not in FORMS:
            raise ValueError(f"form must be one of {FORMS}, got {form!r}")
        self._h = h
        self._form = form
        self._gain = _positive("gain", gain)
        self._forgetting = _positive("forgetting", forgetting)
        self._time_step = _positive("time_step", time_step)
        if np.iscomplexobj(initial_estimate):
            raise ValueError("initial_estimate must be real, got a complex array")
        theta0 = np.asarray(initial_estimate, dtype=float)
        if theta0.shape != (h,):
            raise ValueError(
                f"initial_estimate must have shape ({h},), got {theta0.shape}"
            )
        if not np.all(np.isfinite(theta0)):
            raise ValueError(f"initial_estimate has non-finite entries: {theta0}")
        self._theta0 = theta0.copy()
        self._c = self._gain * self._time_step
        #: +1: the converging law. Tests flip it to -1 to show the sign matters.
        self._sign = 1.0
        # Exact discretization of eq. (10) for a sample held over one step.
        self._decay = math.exp(-self._forgetting * self._time_step)
        self._weight = (1.0 - self._decay) / self._forgetting
        if form == "filtered":
            self._regressor_input = self.DeclareVectorInputPort(
                "filtered_regressor", 3 * h
            )
            self._measurement_input = self.DeclareVectorInputPort(
                "filtered_velocity", 3
            )
        else:
            self._regressor_input = self.DeclareVectorInputPort(
                "position_regressor", 3 * (h + 1)
            )
            self._measurement_input = self.DeclareVectorInputPort(
                "measured_position", 3
            )
        # Discrete state groups: 0 theta_hat, 1 lambda_min(D), 2 ||P||,
        # 3 rejected count, 4 information [vec(D); T], 5 the law's own (if any).
        self._g_theta = self.DeclareDiscreteState(theta0)
        self._g_lam = self.DeclareDiscreteState(1)
        self._g_res = self.DeclareDiscreteState(1)
        self._g_count = self.DeclareDiscreteState(1)
        self._g_info = self.DeclareDiscreteState(h * h + h)
        self._g_extra = (
            self.DeclareDiscreteState(self._initial_extra_state())
            if extra_state
            else None
        )
        self.DeclarePeriodicDiscreteUpdateEvent(self._time_step, 0.0, self._update)
        self._estimated_parameters = self.DeclareStateOutputPort(
            "estimated_parameters", self._g_theta
        )
        self._excitation = self.DeclareStateOutputPort("excitation", self._g_lam)
        self._residual_norm = self.DeclareStateOutputPort("residual_norm", self._g_res)
        self._rejected = self.DeclareStateOutputPort("rejected_count", self._g_count)
        if self._centered:
            # The state holds [vec(D); P = T - D theta_hat]; T is formed on output.
            self._information = self.DeclareVectorOutputPort(
                "information",
                BasicVector(h * h + h),
                self._calc_information,
                prerequisites_of_calc={self.xd_ticket()},
            )
        else:
            self._information = self.DeclareStateOutputPort("information", self._g_info)

    #: True: the information state group holds the residual P = T - D theta_hat
    #: instead of T (accumulated directly, so its rounding is relative to |P|).
    _centered = False

    def _calc_information(self, context, output):
        h = self._h
        info = context.get_discrete_state(self._g_info).value().copy()
        theta = context.get_discrete_state(self._g_theta).value()
        info[h * h :] += info[: h * h].reshape(h, h) @ theta
        output.SetFromVector(info)

    def _initial_extra_state(self) -> np.ndarray:
        raise NotImplementedError

    @property
    def time_step(self) -> float:
        return self._time_step

    @property
    def gain(self) -> float:
        return self._gain

    @property
    def form(self) -> str:
        """ "filtered" or "position": which inputs the block has."""
        return self._form

    def get_input_port_filtered_regressor(self):
        if self._form != "filtered":
            raise RuntimeError("a position-form estimator has no filtered_regressor")
        return self._regressor_input

    def get_input_port_filtered_velocity(self):
        if self._form != "filtered":
            raise RuntimeError("a position-form estimator has no filtered_velocity")
        return self._measurement_input

    def get_input_port_position_regressor(self):
        if self._form != "position":
            raise RuntimeError("a filtered-form estimator has no position_regressor")
        return self._regressor_input

    def get_input_port_measured_position(self):
        if self._form != "position":
            raise RuntimeError("a filtered-form estimator has no measured_position")
        return self._measurement_input

    def get_input_port_regressor(self):
        """The regressor input of either form (filtered_regressor or
        position_regressor)."""
        return self._regressor_input

    def get_input_port_measurement(self):
        """The measurement input of either form (filtered_velocity or
        measured_position)."""
        return self._measurement_input

    def get_output_port_estimated_parameters(self):
        return self._estimated_parameters

    def get_output_port_excitation(self):
        return self._excitation

    def get_output_port_residual_norm(self):
        return self._residual_norm

    def get_output_port_rejected_count(self):
        return self._rejected

    def get_output_port_information(self):
        return self._information

    def _measurement(self, context):
        """(vec(S), y) of this step."""
        S = self._regressor_input.Eval(context)
        y = self._measurement_input.Eval(context)
        if self._form == "position":
            return _position_measurement(S, y, self._h)
        return S, y

    def _update(self, context, discrete_state):
        S, y = self._measurement(context)
        ok, theta, info, lam, res = _estimator_update(
            context.get_discrete_state(self._g_theta).value(),
            context.get_discrete_state(self._g_info).value(),
            S,
            y,
            self._decay,
            self._weight,
            self._c,
            self._law,
            self._sign,
        )
        self._write(discrete_state, context, ok, theta, info, lam, res)
        return EventStatus.Succeeded()

    def _write(self, discrete_state, context, ok, theta, info, lam, res):
        if ok:
            discrete_state.get_mutable_vector(self._g_theta).SetFromVector(theta)
            discrete_state.get_mutable_vector(self._g_info).SetFromVector(info)
            discrete_state.get_mutable_vector(self._g_lam).SetAtIndex(0, lam)
            discrete_state.get_mutable_vector(self._g_res).SetAtIndex(0, res)
        else:
            count = context.get_discrete_state(self._g_count).GetAtIndex(0)
            discrete_state.get_mutable_vector(self._g_count).SetAtIndex(0, count + 1.0)


class FiniteTimeKinematicEstimator(_KinematicEstimatorBase):
    r"""The finite-time kinematic estimator of eqs. (10)-(12), discrete time.

    Auxiliary matrices (eq. 10, forgetting vartheta), exactly discretized for
    samples held over one step h:

        D_k = e^{-vartheta h} D_k-1 + w R_f^T R_f,
        T_k = e^{-vartheta h} T_k-1 + w R_f^T xdot_f,
        w = (1 - e^{-vartheta h}) / vartheta,

    with D(0) = T(0) = 0, then P = T - D theta_hat and the normalized law (12)
    with the sign that converges (theta_tilde = theta_hat - theta, P = -D
    theta_tilde):

        theta_hat_dot = Gamma P / ||P||.

    The default ``discretization="implicit"`` takes the chattering-free
    backward-Euler step of drakeft.laws.kinematic_step_implicit (with exact
    data ||theta_tilde|| never grows); ``"explicit"`` takes the forward-Euler
    step (chatters with amplitude h Gamma). The block works for any DHChain.

    Outputs depend on the state only. ``excitation`` is lambda_min(D),
    ``residual_norm`` is ||P|| = ||T - D theta_hat|| after the step,
    ``information`` is [vec(D) (row-major); T] and ``rejected_count`` counts
    steps whose inputs had a non-finite entry (the state is held).

    .. pydrake_system::

        name: FiniteTimeKinematicEstimator
        input_ports:
        - filtered_regressor
        - filtered_velocity
        output_ports:
        - estimated_parameters
        - excitation
        - residual_norm
        - rejected_count
        - information

    Args:
        num_parameters: h.
        gain: Gamma (m/s), > 0.
        forgetting: vartheta (1/s), > 0.
        initial_estimate: theta_hat(0) (h,), m.
        time_step: update period h (s), > 0.
        discretization: "implicit" (default) or "explicit".
    """

    def __init__(
        self,
        num_parameters: int,
        gain: float,
        forgetting: float,
        initial_estimate,
        time_step: float = 1e-3,
        discretization: str = "implicit",
    ):
        super().__init__(num_parameters, gain, forgetting, time_step, initial_estimate)
        if discretization not in ("implicit", "explicit"):
            raise ValueError(
                "discretization must be 'implicit' or 'explicit', got "
                f"{discretization!r}"
            )
        self._discretization = discretization
        self._law = (
            _LAW_FT_IMPLICIT if discretization == "implicit" else _LAW_FT_EXPLICIT
        )


class GradientKinematicEstimator(_KinematicEstimatorBase):
    r"""The gradient baseline of the paper's Fig. 5, discrete time.

        theta_hat_dot = Gamma_g R_f^T (xdot_f - R_f theta_hat),

    taken with the backward-Euler step of drakeft.laws.gradient_step_implicit
    (stable for any gain, so a gain sweep is not limited by h). It also keeps
    D and T of eq. (10) to report the same diagnostics as
    FiniteTimeKinematicEstimator; they do not drive the estimate.

    .. pydrake_system::

        name: GradientKinematicEstimator
        input_ports:
        - filtered_regressor
        - filtered_velocity
        output_ports:
        - estimated_parameters
        - excitation
        - residual_norm
        - rejected_count
        - information

    Args:
        num_parameters: h.
        gain: Gamma_g (1/s per (1/s)^2, i.e. s), > 0.
        forgetting: vartheta (1/s) of the diagnostic D and T, > 0.
        initial_estimate: theta_hat(0) (h,), m.
        time_step: update period h (s), > 0.
    """

    def __init__(
        self,
        num_parameters: int,
        gain: float,
        forgetting: float,
        initial_estimate,
        time_step: float = 1e-3,
    ):
        super().__init__(num_parameters, gain, forgetting, time_step, initial_estimate)
        self._law = _LAW_GRADIENT


@njit(cache=True)
def _accumulate_residual(D, P, S, y, theta, decay, weight):
    """D <- decay D + w S^T S and P <- decay P + w S^T (y - S theta): eq. (10)
    for D and for P = T - D theta at the current estimate, without forming T."""
    m, h = S.shape
    r = y - laws._matvec(S, theta)
    return _accumulate(D, P, S, r, decay, weight)


@njit(cache=True)
def _centered_update(theta, info, S_flat, y, decay, weight, c, law, sign):
    """_estimator_update with info = [vec(D); P] and P = T - D theta_hat.

    The laws are translation invariant, step(theta, D, T) = theta + step(0, D,
    T - D theta), so they are called at the origin with P. Returns
    (ok, theta, info, lambda_min(D), ||P||) with P after the step.
    """
    h = theta.shape[0]
    m = y.shape[0]
    for i in range(S_flat.shape[0]):
        if not math.isfinite(S_flat[i]):
            return False, theta, info, 0.0, 0.0
    for i in range(m):
        if not math.isfinite(y[i]):
            return False, theta, info, 0.0, 0.0
    S = S_flat.reshape((m, h))
    D = info[: h * h].reshape((h, h))
    P = info[h * h :]
    D2, P2 = _accumulate_residual(D, P, S, y, theta, decay, weight)
    lam, V = laws.symmetric_eigh(D2)
    zero = np.zeros(h)
    if law == _LAW_FT_IMPLICIT:
        step = laws._kinematic_step_implicit(zero, D2, P2, c, lam, V)
    else:
        norm = math.sqrt(np.sum(P2 * P2))
        step = (c / norm) * P2 if norm > 0.0 else zero
    step = sign * step
    P3 = P2 - laws._matvec(D2, step)
    out = np.empty(h * h + h)
    out[: h * h] = D2.ravel()
    out[h * h :] = P3
    return True, theta + step, out, lam[0], math.sqrt(np.sum(P3 * P3))


class PositionKinematicEstimator(_KinematicEstimatorBase):
    r"""The finite-time law (12) on the position itself: no filter, no 1/l1.

    The end-effector position is linear in theta, x = W(q) theta + x0(q), so the
    auxiliary matrices of eq. (10) can be built from W and y = x - x0 directly:

        D(t) = int_0^t e^{-vartheta (t - r)} W^T W dr,
        T(t) = int_0^t e^{-vartheta (t - r)} W^T (x - x0) dr,

    discretized exactly for samples held over one step h,

        D_k = e^{-vartheta h} D_k-1 + w W_k^T W_k,
        T_k = e^{-vartheta h} T_k-1 + w W_k^T (x_k - x0_k),
        w = (1 - e^{-vartheta h}) / vartheta,

    then P = T - D theta_hat and theta_hat_dot = Gamma P / ||P|| (eq. 12, the
    converging sign), with the implicit (chattering-free) step of
    drakeft.laws.kinematic_step_implicit by default. T = D theta holds exactly
    for noise-free x, so the estimate converges in finite time as with the
    filtered form (Theorem 1: D > 0 once the arm has moved). With noise d on x,
    T - D theta = int e^{-vartheta (t - r)} W^T d dr: the noise enters at its
    own size, where the filtered form's xdot_f = (x - x_f)/l1 multiplies it by
    1/l1 (100 in the paper). The fixed point D^-1 T is then the
    exponentially weighted least-squares estimate of theta, whose floor is
    plain least squares on the same samples (the minimum-variance unbiased
    estimate for white Gaussian d). Measured on the paper's 40-s trajectory
    (1 ms samples, 1-dBW noise): the expected final max_j |theta_hat_j -
    theta_j| of plain least squares is 0.181 sigma (0.905 mm at sigma =
    0.005; a1 and d3 are correlated at -0.993 there). The forgetting raises
    it by 0.8 % at vartheta = 0.015 1/s (the paper's), but a single seed's
    ratio to its floor is then 1.04 +- 0.31; at 0.001 1/s by < 0.01 %, and
    the ratio is 1.001 +- 0.022 (benchmarks/kinematic_position_noise.py
    --floor-analysis).

    The state holds D and the residual P = T - D theta_hat itself, accumulated
    as P_k = e^{-vartheta h} P_k-1 + w W_k^T (y_k - W_k theta_hat_k-1) and moved
    with the step (P <- P - D delta). The laws are translation invariant, so they
    take P directly. Accumulating T instead leaves a rounding residual relative
    to |T| (~20 m s after 40 s): measured 1.2e-9 m of final error noise-free on
    the paper's trajectory, against 1.2e-10 m (the DH model's own mismatch to
    the URDF, ~1e-11 m, amplified by cond(D) ~ 1e4) with P.

    The inputs are those of KinematicFilter (this block replaces the filter and
    estimator pair); the outputs are those of FiniteTimeKinematicEstimator, with
    the same meaning (``excitation`` = lambda_min(D), ``residual_norm`` =
    ||T - D theta_hat|| after the step, ``information`` = [vec(D); T],
    ``rejected_count`` = steps with a non-finite input, held). Outputs depend on
    the state only.

    .. pydrake_system::

        name: PositionKinematicEstimator
        input_ports:
        - position_regressor
        - measured_position
        output_ports:
        - estimated_parameters
        - excitation
        - residual_norm
        - rejected_count
        - information

    ``position_regressor`` is W_a = [W, x0] (3 x (h+1) row-major, m) as output
    by KinematicRegressor; ``measured_position`` is x (m), in the chain's frame 0.

    Args:
        num_parameters: h.
        gain: Gamma (m/s), > 0.
        forgetting: vartheta (1/s), > 0.
        initial_estimate: theta_hat(0) (h,), m.
        time_step: update period h (s), > 0.
        discretization: "implicit" (default) or "explicit".
    """

    def __init__(
        self,
        num_parameters: int,
        gain: float,
        forgetting: float,
        initial_estimate,
        time_step: float = 1e-3,
        discretization: str = "implicit",
    ):
        super().__init__(
            num_parameters, gain, forgetting, time_step, initial_estimate, "position"
        )
        if discretization not in ("implicit", "explicit"):
            raise ValueError(
                "discretization must be 'implicit' or 'explicit', got "
                f"{discretization!r}"
            )
        self._law = (
            _LAW_FT_IMPLICIT if discretization == "implicit" else _LAW_FT_EXPLICIT
        )

    _centered = True

    def _update(self, context, discrete_state):
        S, y = self._measurement(context)
        ok, theta, info, lam, res = _centered_update(
            context.get_discrete_state(self._g_theta).value(),
            context.get_discrete_state(self._g_info).value(),
            S,
            y,
            self._decay,
            self._weight,
            self._c,
            self._law,
            self._sign,
        )
        self._write(discrete_state, context, ok, theta, info, lam, res)
        return EventStatus.Succeeded()


@njit(cache=True)
def _rls_update(theta, theta0, info, prior, lam_prev, S_flat, y, decay, weight, d_min):
    """One step of KinematicRLSEstimator, info = [vec(D); P = T - D theta_hat].
    Returns (ok, theta, info, prior, lambda_min(D), ||P||)."""
    h = theta.shape[0]
    m = y.shape[0]
    for i in range(S_flat.shape[0]):
        if not math.isfinite(S_flat[i]):
            return False, theta, info, prior, 0.0, 0.0
    for i in range(m):
        if not math.isfinite(y[i]):
            return False, theta, info, prior, 0.0, 0.0
    S = S_flat.reshape((m, h))
    D = info[: h * h].reshape((h, h))
    P = info[h * h :]
    # Covariance bounding: forget only while lambda_min(D + d I) stays >= d_min.
    full_min = max(lam_prev, 0.0) + prior
    rho = decay
    if rho * full_min < d_min:
        rho = min(1.0, d_min / full_min)
    D2, P2 = _accumulate_residual(D, P, S, y, theta, rho, weight)
    d2 = rho * prior
    lam, V = laws.symmetric_eigh(D2)
    # delta = (D + d I)^-1 (T + d theta0 - (D + d I) theta)
    b = P2 + d2 * (theta0 - theta)
    p = laws._matTvec(V, b)
    coef = np.empty(h)
    for i in range(h):
        coef[i] = p[i] / (max(lam[i], 0.0) + d2)
    delta = laws._matvec(V, coef)
    P3 = P2 - laws._matvec(D2, delta)
    out = np.empty(h * h + h)
    out[: h * h] = D2.ravel()
    out[h * h :] = P3
    return True, theta + delta, out, d2, lam[0], math.sqrt(np.sum(P3 * P3))


class KinematicRLSEstimator(_KinematicEstimatorBase):
    r"""Recursive least squares with exponential forgetting and bounded covariance.

    The estimate minimizes the exponentially weighted squared error of the
    measurement y = S theta (S = W, y = x - x0 in the position form; S = R_f,
    y = xdot_f in the filtered form) plus a decaying prior:

        theta_k = argmin sum_j w rho_{j+1..k} ||y_j - S_j theta||^2
                  + d_k ||theta - theta_0||^2,

    i.e. the covariance-form RLS recursion with P_0 = p_0 I,

        P^- = P_k-1 / rho_k,  G = P^- S^T (S P^- S^T + I / w)^-1,
        theta_k = theta_k-1 + G (y_k - S theta_k-1),  P_k = P^- - G S P^-,

    computed in its information form, which has no cancellation (P_0 = 1e12 I
    would lose every digit in P^- - G S P^-):

        D_k = rho_k D_k-1 + w S^T S,  T_k = rho_k T_k-1 + w S^T y,
        d_k = rho_k d_k-1 (d_0 = 1 / p_0),
        theta_k = (D_k + d_k I)^-1 (T_k + d_k theta_0),  P_k = (D_k + d_k I)^-1.

    The state holds D and the residual r = T - D theta_hat rather than T
    (r_k = rho r_k-1 + w S^T (y - S theta_k-1), then r <- r - D delta), so that
    rounding is relative to |r|, not to |T|; the step delta = theta_k - theta_k-1
    = (D_k + d_k I)^-1 (r + d_k (theta_0 - theta_k-1)) uses the eigen-
    decomposition that also gives ``excitation``.

    D and T are those of eq. (10) (w = (1 - e^{-vartheta h}) / vartheta), so the
    outputs mean what they mean for the other estimators. Forgetting
    rho = e^{-vartheta h}, bounded: when rho lambda_min(D_k-1 + d_k-1 I) would
    fall below 1 / p_max (covariance windup while the arm rests), rho is raised
    to keep lambda_max(P_k) <= p_max; while the information is still below
    1 / p_max nothing is forgotten. p_max = p_0 by default.

    .. pydrake_system::

        name: KinematicRLSEstimator
        input_ports:
        - position_regressor
        - measured_position
        output_ports:
        - estimated_parameters
        - excitation
        - residual_norm
        - rejected_count
        - information

    With ``form="filtered"`` the inputs are ``filtered_regressor`` and
    ``filtered_velocity`` instead (from a KinematicFilter). ``excitation`` is
    lambda_min(D) (data only, without the prior), ``residual_norm`` is
    ||T - D theta_hat|| (the prior's pull, ~d_k ||theta_hat - theta_0||).

    Args:
        num_parameters: h.
        forgetting: vartheta (1/s), > 0.
        initial_estimate: theta_0 (h,), m.
        time_step: update period h (s), > 0.
        initial_covariance: p_0 (units of 1/D: 1/s for the position form), > 0.
            The prior biases the estimate by about ||theta_hat(0) - theta|| /
            (p_0 lambda_min(D)); the default 1e12 leaves 1e-10 m on the paper's
            trajectory (lambda_min(D) ~ 1e-2 s at 40 s for Baxter's DH lengths)
            but 7e-9 m for the 17 joint-origin combinations, which that
            trajectory barely excites.
        covariance_bound: p_max >= p_0 (default p_0).
        form: "position" (default) or "filtered".
    """

    def __init__(
        self,
        num_parameters: int,
        forgetting: float,
        initial_estimate,
        time_step: float = 1e-3,
        initial_covariance: float = 1e12,
        covariance_bound: float | None = None,
        form: str = "position",
    ):
        p0 = _positive("initial_covariance", initial_covariance)
        p_max = (
            p0
            if covariance_bound is None
            else _positive("covariance_bound", covariance_bound)
        )
        self._p0 = p0
        self._d_min = 1.0 / p_max
        super().__init__(
            num_parameters,
            1.0,
            forgetting,
            time_step,
            initial_estimate,
            form,
            extra_state=1,
        )

    _centered = True

    def _initial_extra_state(self) -> np.ndarray:
        return np.array([1.0 / self._p0])

    def _update(self, context, discrete_state):
        S, y = self._measurement(context)
        ok, theta, info, prior, lam, res = _rls_update(
            context.get_discrete_state(self._g_theta).value(),
            self._theta0,
            context.get_discrete_state(self._g_info).value(),
            context.get_discrete_state(self._g_extra).GetAtIndex(0),
            context.get_discrete_state(self._g_lam).GetAtIndex(0),
            S,
            y,
            self._decay,
            self._weight,
            self._d_min,
        )
        self._write(discrete_state, context, ok, theta, info, lam, res)
        if ok:
            discrete_state.get_mutable_vector(self._g_extra).SetAtIndex(0, prior)
        return EventStatus.Succeeded()
