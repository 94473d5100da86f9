"""Online identification: a recorded log replayed through a Drake diagram.

Layer: systems (and the small runner that builds and advances the diagram).

    JointLogSource --estimated_state, actuation--> FilteredLogRegressor
        --regressor, torque--> EstimatorSystem(FiniteTimeEstimator, None)
        --estimated_parameters-->

Every block updates at the log's own (irregular) stamps: the runner advances the
Simulator from stamp to stamp and the blocks use per-step discrete updates, each
taking its step h from the context's time and the time of its previous update
(kept in its state), never an assumed period. The diagram must hold no other
timed events (a periodic publish would add Simulator steps between stamps, where
the blocks would take the held sample for a new one).

The estimator numerics are drakeft.online's (one implementation) and the
estimator block is drakeft.systems.estimators.EstimatorSystem with measured steps
(``time_step=None``). The regressor kernel is drakeft.dynamics.
acceleration_kernel; FilteredLogRegressor is separate from drakeft.systems.
regressors.FilteredRegressor / MomentumFilter because those update at a fixed
period (the momentum filter's discretization assumes one h), while a recorded
log's steps jitter (0.7 to 9 ms on a real arm).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem

from drakeft.dynamics import acceleration_kernel
from drakeft.identification.batch import LinearFit
from drakeft.identification.model import IdentificationModel, local_polynomial
from drakeft.kernels.log_regressor import log_filter_step, log_midpoint
from drakeft.online.estimators import FiniteTimeEstimator
from drakeft.systems.estimators import EstimatorSystem

__all__ = [
    "FilteredLogRegressor",
    "LogEstimatorSystem",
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


def _regressor_step(
    x, q, v, tau, h, alpha, C, W, YW, jm, coulomb, cols, Y, qm, vm, am
) -> bool:
    """FilteredLogRegressor's update on its state x in place (see its docstring):
    the midpoint (drakeft.kernels.log_regressor.log_midpoint), its regressor Y
    (drakeft.dynamics.acceleration_kernel), then the filter step (log_filter_step).
    Returns False (x unchanged) if the data are not finite."""
    log_midpoint(x, q, v, h, qm, vm, am)
    if acceleration_kernel(qm, vm, am, C, W, YW, jm, Y) != 0:
        return False
    return log_filter_step(x, v, tau, alpha, jm, coulomb, cols, Y)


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
        dynamic = model.dynamic
        coulomb = (
            int(dynamic.term_indices("coulomb")[0])
            if "coulomb" in dynamic.joint_model.terms
            else -1
        )
        if coulomb >= 0 and dynamic.joint_model.coulomb_velocity <= 0:
            raise ValueError("the Coulomb term needs a coulomb_velocity > 0")
        self._kernel_data = (
            *dynamic.acceleration_arguments(),
            coulomb,
            np.ascontiguousarray(model.base.column_indices, dtype=np.intp),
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


class LogEstimatorSystem(EstimatorSystem):
    """drakeft.systems.estimators.EstimatorSystem with measured steps
    (``time_step=None``): the estimator runs at the stamps of a replayed log, h
    being the time since the previous update. Kept under this name for old code.

    With drakeft.online.FiniteTimeEstimator this is the FT estimate Q B_c of
    eqs. (13), (18)-(19), (23). ``status`` is [rejected samples, updates].

    Args:
        estimator: an estimator of the drakeft.online protocol.
    """

    def __init__(self, estimator):
        super().__init__(estimator, time_step=None)


def replay(
    model: IdentificationModel,
    log,
    *,
    time_constant: float = 0.05,
    forgetting: float = 1e-3,
    initial_information: float = 1e-6,
    record_period: float = 0.05,
) -> tuple[LinearFit, dict]:
    """Replays ``log`` (columns in the model's joint order) through
    JointLogSource -> FilteredLogRegressor -> EstimatorSystem(
    drakeft.online.FiniteTimeEstimator(forgetting, initial_information),
    time_step=None) (measured steps).
    The default forgetting (1e-3 1/s) weighs a 20-s log almost uniformly.

    Returns:
        (fit, history): the estimate at the end of the log as a LinearFit (std
        NaN: an online estimate has none), and {"t", "estimate"} sampled every
        ``record_period`` s (for the convergence figure).
    """
    n, p = model.num_joints, model.base.num_base
    # Simulator time from 0: stamps such as 1.7e9 s (epoch) keep only ~0.2 us.
    t_origin = float(log.t[0])
    log = dataclasses.replace(log, t=log.t - t_origin)
    builder = DiagramBuilder()
    source = builder.AddSystem(JointLogSource(log))
    regressor = builder.AddSystem(FilteredLogRegressor(model, time_constant))
    estimator = builder.AddSystem(
        EstimatorSystem(
            FiniteTimeEstimator(
                p,
                n,
                forgetting=forgetting,
                initial_information=initial_information,
            ),
            time_step=None,
        )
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
    reg_context = regressor.GetMyContextFromRoot(context)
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
            "regressor_rejected_samples": int(
                reg_context.get_discrete_state(0).get_value()[-1]
            ),
            "updates": int(status[1]),
            "excitation": float(excitation),
        },
    )
    history = {"t": np.array(times) + t_origin, "estimate": np.array(estimates)}
    return fit, history
