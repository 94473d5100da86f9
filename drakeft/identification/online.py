"""Online identification: a recorded log replayed through a Drake diagram.

Layer: systems (and the small runner that builds and advances the diagram).

    JointLogSource --estimated_state, actuation--> FilteredLogRegressor
        --regressor, torque--> FiniteTimeLogEstimator --estimated_parameters-->

Every block updates at the log's own (irregular) stamps: the runner advances the
Simulator from stamp to stamp and the blocks use per-step discrete updates, each
taking its step h from the context's time and the time of its previous update
(kept in its state), never an assumed period. The diagram must hold no other
timed events (a periodic publish would add Simulator steps between stamps, where
the blocks would take the held sample for a new one).

This module holds minimal versions of the acceleration-free regressor block and
the finite-time estimator block that the shared signal blocks
(drakeft/systems/regressors.py, drakeft/systems/estimators.py) will provide; the
math is the paper's (eqs. 13, 18-19, 23) on filtered data.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem

from drakeft.dynamics import slotine_li_kernel
from drakeft.identification.batch import LinearFit
from drakeft.identification.model import IdentificationModel, local_polynomial

__all__ = [
    "FilteredLogRegressor",
    "FiniteTimeLogEstimator",
    "JointLogSource",
    "replay",
]


class JointLogSource(LeafSystem):
    """Outputs the log's sample at or before the context's time (zero-order hold
    of the measured samples; no interpolation, no assumed period).

    .. pydrake_system::

        name: JointLogSource
        output_ports:
        - estimated_state
        - actuation

    - ``estimated_state``: [q; v] of the sample (rad, rad/s).
    - ``actuation``: its measured tau (N m).

    Args:
        log: a JointLog. If it has no v, v is the derivative of a local cubic
            fit of q (model.local_polynomial; a non-causal pre-processing step).
    """

    def __init__(self, log):
        super().__init__()
        n = log.num_joints
        self._t = log.t
        v = log.v
        if v is None:
            v = local_polynomial(log.t, log.q, 0.04, 3)[1]
        self._x = np.ascontiguousarray(np.hstack([log.q, v]))
        self._tau = log.tau
        self._state = self.DeclareVectorOutputPort(
            "estimated_state", BasicVector(2 * n), self._calc_state
        )
        self._actuation = self.DeclareVectorOutputPort(
            "actuation", BasicVector(n), self._calc_actuation
        )

    def _index(self, context) -> int:
        k = int(np.searchsorted(self._t, context.get_time(), side="right")) - 1
        return min(max(k, 0), self._t.size - 1)

    def _calc_state(self, context, output):
        output.SetFromVector(self._x[self._index(context)])

    def _calc_actuation(self, context, output):
        output.SetFromVector(self._tau[self._index(context)])

    def get_output_port_estimated_state(self):
        return self._state

    def get_output_port_actuation(self):
        return self._actuation


@njit(cache=True)
def _regressor_step(
    x, q, v, tau, h, alpha, C, S_full, W, YW, cols, flags, vc, Y, qm, vm, am
):  # pragma: no cover
    """FilteredLogRegressor's update on its state x in place (see its docstring):
    the midpoint base regressor Y_r (rigid columns from the Newton-Euler kernel,
    then viscous, Coulomb and armature columns if flags[0], flags[1]), gathered
    at ``cols``, and the filter step. Returns False (x unchanged) if the kernel
    rejects the data (non-finite)."""
    n = q.shape[0]
    p = cols.shape[0]
    for i in range(n):
        qm[i] = 0.5 * (q[i] + x[2 + i])
        vm[i] = 0.5 * (v[i] + x[2 + n + i])
        am[i] = (v[i] - x[2 + n + i]) / h
    if slotine_li_kernel(qm, vm, vm, am, C, S_full, W, YW) != 0:
        return False
    for i in range(n):
        if not np.isfinite(tau[i]):
            return False
    m = 10 * n
    for i in range(n):
        for j in range(m, Y.shape[1]):
            Y[i, j] = 0.0
        for j in range(m):
            Y[i, j] = S_full[i, j]
        c = m
        if flags[0]:
            Y[i, c + i] = vm[i]
            # the mean of the endpoint values, as tau_m: tanh is far from
            # linear over one step near v = 0
            Y[i, c + n + i] = 0.5 * (np.tanh(v[i] / vc) + np.tanh(x[2 + n + i] / vc))
            c += 2 * n
        if flags[1]:
            Y[i, c + i] = am[i]
    b = 1.0 - alpha
    s0 = 2 + 3 * n
    for i in range(n):
        for j in range(p):
            k = s0 + i * p + j
            x[k] = alpha * x[k] + b * Y[i, cols[j]]
        k = s0 + n * p + i
        x[k] = alpha * x[k] + b * 0.5 * (tau[i] + x[2 + 2 * n + i])
    return True


class FilteredLogRegressor(LeafSystem):
    """The base regressor and torque of the midpoint of the last two samples,
    both passed through the same low-pass filter 1/(l s + 1).

    With samples k-1, k (stamps t_{k-1} < t_k, h = t_k - t_{k-1}):

        q_m = (q_k + q_{k-1})/2,  v_m = (v_k + v_{k-1})/2,  a_m = (v_k - v_{k-1})/h,
        tau_m = (tau_k + tau_{k-1})/2,
        Y_r = Y_r(q_m, v_m, a_m) but with the Coulomb column
              (tanh(v_k/v_c) + tanh(v_{k-1}/v_c))/2 (tanh is far from linear
              over one step near v = 0),
        S_f <- e^{-h/l} S_f + (1 - e^{-h/l}) Y_r,
        tau_f <- e^{-h/l} tau_f + (1 - e^{-h/l}) tau_m.

    Y_r theta_r = tau holds at every (q, v, a), and S_f, tau_f are the same
    linear combination of those pairs, so S_f theta_r = tau_f exactly: filtering
    needs no acceleration sensor and its discretization cannot bias the estimate;
    a_m is second-order accurate at the midpoint.

    .. pydrake_system::

        name: FilteredLogRegressor
        input_ports:
        - estimated_state
        - actuation
        output_ports:
        - regressor
        - torque

    - ``estimated_state``: [q; v] (rad, rad/s); ``actuation``: tau (N m).
    - ``regressor``: S_f (N x P_r, row-major); ``torque``: tau_f (N m). Both from
      state (no direct feedthrough).

    Args:
        model: the IdentificationModel (its base regressor, friction included).
        time_constant: l (s), > 0.
    """

    def __init__(self, model: IdentificationModel, time_constant: float = 0.05):
        super().__init__()
        if not (math.isfinite(time_constant) and time_constant > 0):
            raise ValueError(f"time_constant must be > 0 s, got {time_constant}")
        self._model = model
        self._l = float(time_constant)
        n, p = model.num_joints, model.base.num_base
        self._n, self._p = n, p
        C, W, YW = model.regressor.kernel_arguments()
        self._kernel_data = (
            C,
            np.zeros((n, 10 * n)),
            W,
            YW,
            np.ascontiguousarray(model.base.column_indices, dtype=np.intp),
            np.array([model.friction, model.armature]),
            float(model.coulomb_velocity),
            np.zeros((n, model.num_parameters)),
            np.zeros(n),
            np.zeros(n),
            np.zeros(n),
        )
        # [t_prev, valid, q, v, tau (previous sample), S_f (N P), tau_f (N),
        #  rejected samples]
        self._size = 2 + 3 * n + n * p + n + 1
        self._xd = self.DeclareDiscreteState(self._size)
        self.DeclarePerStepDiscreteUpdateEvent(self._update)
        self._state_in = self.DeclareVectorInputPort("estimated_state", 2 * n)
        self._actuation = self.DeclareVectorInputPort("actuation", n)
        s0 = 2 + 3 * n
        self._regressor = self.DeclareVectorOutputPort(
            "regressor",
            BasicVector(n * p),
            lambda c, o: o.SetFromVector(self._get(c)[s0 : s0 + n * p]),
            prerequisites_of_calc={self.xd_ticket()},
        )
        self._torque = self.DeclareVectorOutputPort(
            "torque",
            BasicVector(n),
            lambda c, o: o.SetFromVector(self._get(c)[s0 + n * p : s0 + n * p + n]),
            prerequisites_of_calc={self.xd_ticket()},
        )

    def _get(self, context):
        return context.get_discrete_state(self._xd).get_value()

    def _update(self, context, discrete_state):
        n = self._n
        x = discrete_state.get_mutable_value(self._xd)
        t = context.get_time()
        xs = self._state_in.Eval(context)
        tau = self._actuation.Eval(context)
        q, v = xs[:n], xs[n:]
        if x[1] > 0.0 and t > x[0]:
            h = t - x[0]
            if not _regressor_step(
                x, q, v, tau, h, math.exp(-h / self._l), *self._kernel_data
            ):
                x[-1] += 1.0  # rejected: keep the last good sample as previous
                return
        x[0] = t
        x[1] = 1.0
        x[2 : 2 + n] = q
        x[2 + n : 2 + 2 * n] = v
        x[2 + 2 * n : 2 + 3 * n] = tau

    def get_input_port_estimated_state(self):
        return self._state_in

    def get_input_port_actuation(self):
        return self._actuation

    def get_output_port_regressor(self):
        return self._regressor

    def get_output_port_torque(self):
        return self._torque


@njit(cache=True)
def _estimator_step(U, B, S, y, decay, h, shift, L, theta):  # pragma: no cover
    """U <- decay U + h S^T S, B <- decay B + h S^T y (in place), then
    theta = (U + shift I)^-1 B by Cholesky (L: workspace). Returns False, and
    leaves theta unchanged, if S or y is not finite or U + shift I is not
    numerically positive definite."""
    n, p = S.shape
    for i in range(n):
        if not np.isfinite(y[i]):
            return False
        for j in range(p):
            if not np.isfinite(S[i, j]):
                return False
    _information_update(U, B, S, y, decay, h)
    for j in range(p):
        acc = U[j, j] + shift
        for k in range(j):
            acc -= L[j, k] * L[j, k]
        if not (acc > 0.0):
            return False
        d = np.sqrt(acc)
        L[j, j] = d
        for i in range(j + 1, p):
            acc = U[i, j]
            for k in range(j):
                acc -= L[i, k] * L[j, k]
            L[i, j] = acc / d
    for j in range(p):  # L z = B, then L^T theta = z
        acc = B[j]
        for k in range(j):
            acc -= L[j, k] * theta[k]
        theta[j] = acc / L[j, j]
    for j in range(p - 1, -1, -1):
        acc = theta[j]
        for k in range(j + 1, p):
            acc -= L[k, j] * theta[k]
        theta[j] = acc / L[j, j]
    return True


@njit(cache=True)
def _information_update(U, B, S, y, decay, h):  # pragma: no cover
    """U <- decay U + h S^T S, B <- decay B + h S^T y (in place)."""
    n, p = S.shape
    for i in range(p):
        for j in range(i + 1):
            s = 0.0
            for k in range(n):
                s += S[k, i] * S[k, j]
            v = decay * U[i, j] + h * s
            U[i, j] = v
            U[j, i] = v
        s = 0.0
        for k in range(n):
            s += S[k, i] * y[k]
        B[i] = decay * B[i] + h * s


class FiniteTimeLogEstimator(LeafSystem):
    """The finite-time estimate Q B_c (eqs. 13, 18-19, 23) of y = S theta.

    At every update, with h the time since the previous one,

        U <- e^{-delta h} U + h S^T S,   B <- e^{-delta h} B + h S^T y,
        theta = (U + e^{-delta t} eta I)^{-1} B     (Cholesky),

    so theta = (I - F) theta_true -> theta_true in finite time once U is
    positive definite (eq. 23). A sample with a non-finite entry, or a solve that
    fails, leaves the estimate unchanged and is counted in ``status``.

    .. pydrake_system::

        name: FiniteTimeLogEstimator
        input_ports:
        - regressor
        - torque
        output_ports:
        - estimated_parameters
        - excitation
        - status

    - ``regressor``: S (N x P, row-major); ``torque``: y (N m).
    - ``estimated_parameters``: theta (state). ``excitation``: lambda_min(U).
    - ``status``: [rejected samples, updates].

    Args:
        num_outputs: N. num_parameters: P.
        forgetting: delta (1/s), >= 0 (0: every sample weighs the same).
        initial_information: eta (> 0), the weight of the prior theta = 0.
    """

    def __init__(
        self,
        num_outputs: int,
        num_parameters: int,
        forgetting: float = 0.0,
        initial_information: float = 1e-6,
    ):
        super().__init__()
        if not (math.isfinite(forgetting) and forgetting >= 0):
            raise ValueError(f"forgetting must be >= 0 (1/s), got {forgetting}")
        if not (math.isfinite(initial_information) and initial_information > 0):
            raise ValueError(
                f"initial_information must be > 0, got {initial_information}"
            )
        n, p = int(num_outputs), int(num_parameters)
        self._n, self._p = n, p
        self._delta = float(forgetting)
        self._eta = float(initial_information)
        # [t_prev, valid, rejected, updates, U (P^2), B (P)] and theta apart
        self._info = self.DeclareDiscreteState(4 + p * p + p)
        self._theta = self.DeclareDiscreteState(p)
        self._L = np.zeros((p, p))  # Cholesky workspace
        self._work = np.zeros(p)
        self.DeclarePerStepDiscreteUpdateEvent(self._update)
        self._regressor = self.DeclareVectorInputPort("regressor", n * p)
        self._torque = self.DeclareVectorInputPort("torque", n)
        self._estimate = self.DeclareStateOutputPort(
            "estimated_parameters", self._theta
        )
        self._excitation = self.DeclareVectorOutputPort(
            "excitation",
            BasicVector(1),
            self._calc_excitation,
            prerequisites_of_calc={self.xd_ticket()},
        )
        self._status = self.DeclareVectorOutputPort(
            "status",
            BasicVector(2),
            lambda c, o: o.SetFromVector(
                c.get_discrete_state(self._info).get_value()[2:4]
            ),
            prerequisites_of_calc={self.xd_ticket()},
        )

    def _update(self, context, discrete_state):
        n, p = self._n, self._p
        info = discrete_state.get_mutable_value(self._info)
        t = context.get_time()
        if info[1] > 0.0 and t > info[0]:
            h = t - info[0]
            S = self._regressor.Eval(context).reshape(n, p)
            y = self._torque.Eval(context)
            U = info[4 : 4 + p * p].reshape(p, p)
            B = info[4 + p * p :]
            theta = discrete_state.get_mutable_value(self._theta)
            self._work[:] = theta
            ok = _estimator_step(
                U,
                B,
                S,
                y,
                math.exp(-self._delta * h),
                h,
                self._eta * math.exp(-self._delta * t),
                self._L,
                self._work,
            )
            if ok:
                theta[:] = self._work
                info[3] += 1.0
            else:
                info[2] += 1.0
        info[0] = t
        info[1] = 1.0

    def _calc_excitation(self, context, output):
        p = self._p
        U = context.get_discrete_state(self._info).get_value()[4 : 4 + p * p]
        output.SetFromVector([float(np.linalg.eigvalsh(U.reshape(p, p))[0])])

    def get_input_port_regressor(self):
        return self._regressor

    def get_input_port_torque(self):
        return self._torque

    def get_output_port_estimated_parameters(self):
        return self._estimate

    def get_output_port_excitation(self):
        return self._excitation

    def get_output_port_status(self):
        return self._status


def replay(
    model: IdentificationModel,
    log,
    *,
    time_constant: float = 0.05,
    forgetting: float = 0.0,
    initial_information: float = 1e-6,
    record_period: float = 0.05,
) -> tuple[LinearFit, dict]:
    """Replays ``log`` (columns in the model's joint order) through
    JointLogSource -> FilteredLogRegressor -> FiniteTimeLogEstimator.

    Returns:
        (fit, history): the estimate at the end of the log as a LinearFit (std
        NaN: an online estimate has none), and {"t", "estimate"} sampled every
        ``record_period`` s (for the convergence figure).
    """
    n, p = model.num_joints, model.base.num_base
    builder = DiagramBuilder()
    source = builder.AddSystem(JointLogSource(log))
    regressor = builder.AddSystem(FilteredLogRegressor(model, time_constant))
    estimator = builder.AddSystem(
        FiniteTimeLogEstimator(n, p, forgetting, initial_information)
    )
    builder.Connect(
        source.get_output_port_estimated_state(),
        regressor.get_input_port_estimated_state(),
    )
    builder.Connect(
        source.get_output_port_actuation(), regressor.get_input_port_actuation()
    )
    builder.Connect(
        regressor.get_output_port_regressor(), estimator.get_input_port_regressor()
    )
    builder.Connect(
        regressor.get_output_port_torque(), estimator.get_input_port_torque()
    )
    # No periodic events (a LogVectorOutput would add steps between the stamps,
    # where the blocks would see a held sample as a new one): the estimate is
    # recorded from the loop below.
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    context.SetTime(float(log.t[0]))
    simulator.Initialize()
    # A step from t_k to t_{k+1} runs the per-step updates at t_k: sample k.
    # Two extra steps flush the last sample through the regressor's state.
    t = log.t
    tail = t[-1] + np.array([1e-6, 2e-6])
    est_context = estimator.GetMyContextFromRoot(context)
    estimate_port = estimator.get_output_port_estimated_parameters()
    times, estimates = [], []
    next_record = t[0]
    for tk in np.concatenate([t[1:], tail]):
        simulator.AdvanceTo(float(tk))
        if tk >= next_record:
            times.append(float(tk))
            estimates.append(estimate_port.Eval(est_context).copy())
            next_record = tk + record_period
    theta = estimator.get_output_port_estimated_parameters().Eval(est_context)
    status = estimator.get_output_port_status().Eval(est_context)
    excitation = estimator.get_output_port_excitation().Eval(est_context)[0]
    # residual on the fitted part, unfiltered, for reporting
    fit = LinearFit(
        model.base.names,
        np.array(theta),
        np.full(p, np.nan),
        np.full(n, np.nan),
        {
            "time_constant_s": time_constant,
            "forgetting_per_s": forgetting,
            "initial_information": initial_information,
            "rejected_samples": int(status[0]),
            "updates": int(status[1]),
            "excitation": float(excitation),
        },
    )
    return fit, {"t": np.array(times), "estimate": np.array(estimates)}
