"""Dynamic regressor blocks: the measurement model y = S Phi for the estimators.

``AccelerationRegressor`` is the paper's mode (it reads the plant's acceleration);
``FilteredRegressor`` is the acceleration-free momentum form filtered by
1/(l s + 1) (drakeft.dynamics.MomentumFilter). Both output ``regressor`` (S,
N x P row-major) and ``torque`` (y, N), in base coordinates when given a
BaseParameters, for drakeft.systems.estimators.EstimatorSystem.

Layer: systems.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from drakeft.dynamics import (
    DynamicRegressor,
    InertialRegressor,
    JointModel,
    MomentumFilter,
    acceleration_kernel,
    slotine_li_kernel,
)

__all__ = ["AccelerationRegressor", "FilteredRegressor"]


def _model(regressor, joint_model):
    if isinstance(regressor, DynamicRegressor):
        if joint_model is not None:
            raise ValueError("pass joint_model only with an InertialRegressor")
        return regressor
    if isinstance(regressor, InertialRegressor):
        if joint_model is None or not joint_model.terms:
            return None  # inertial only: the plain kernel
        return DynamicRegressor(regressor, joint_model)
    raise ValueError(
        "regressor must be an InertialRegressor or DynamicRegressor, got "
        f"{type(regressor).__name__}"
    )


def _columns(num_parameters: int, base_parameters) -> np.ndarray:
    if base_parameters is None:
        return np.arange(num_parameters, dtype=np.intp)
    if base_parameters.num_standard != num_parameters:
        raise ValueError(
            f"base_parameters has {base_parameters.num_standard} standard parameters, "
            f"the regressor {num_parameters}"
        )
    return np.ascontiguousarray(base_parameters.column_indices, dtype=np.intp)


class AccelerationRegressor(LeafSystem):
    r"""The identification regressor of eq. (6) (with joint terms): S = Y_r(q, v, vdot).

        tau = Y(q, qdot, qddot) Phi = (M + I_a) qddot + C qdot + g + f(qdot),

    reduced to the base columns S_r = Y[:, base.column_indices] when given
    BaseParameters (Remark 4: S_r Phi_r = Y Phi). ``torque`` passes the applied
    torque through, so (regressor, torque) is a consistent sample of y = S Phi
    whenever ``generalized_acceleration`` is the acceleration that torque
    produces (the plant's output: this block reads the plant's acceleration).
    Both outputs are direct feedthrough, computed on evaluation.

    .. pydrake_system::

        name: AccelerationRegressor
        input_ports:
        - estimated_state
        - generalized_acceleration
        - actuation
        output_ports:
        - regressor
        - torque

    - ``estimated_state``: [q; qdot] (rad, rad/s), 2N.
    - ``generalized_acceleration``: qddot (rad/s^2), N.
    - ``actuation``: applied joint torque (N m), N.
    - ``regressor``: S (N x P row-major; P = num_parameters).
    - ``torque``: the applied torque (N m).

    Args:
        regressor: an InertialRegressor or a DynamicRegressor.
        base_parameters: BaseParameters of that regressor's Phi, or None (all
            columns).
        joint_model: joint terms appended to an InertialRegressor (or None).
    """

    def __init__(self, regressor, base_parameters=None, joint_model=None):
        super().__init__()
        self._dynamic = _model(regressor, joint_model)
        inertial = regressor if self._dynamic is None else self._dynamic.inertial
        n = inertial.num_joints
        p_all = 10 * n if self._dynamic is None else int(self._dynamic.num_parameters)
        self._cols = _columns(p_all, base_parameters)
        self._n, self._p = n, self._cols.size
        self._S_all = np.empty((n, p_all))
        self._S = np.empty((n, self._p))  # its columns self._cols
        if self._dynamic is None:
            chain = inertial.chain  # the ChainModel (C, W, YW)
            self._args = (chain.C, self._S_all, chain.W, chain.YW)
        else:
            self._args = self._dynamic.acceleration_arguments()
        self._state = self.DeclareVectorInputPort("estimated_state", BasicVector(2 * n))
        self._acceleration = self.DeclareVectorInputPort(
            "generalized_acceleration", BasicVector(n)
        )
        self._actuation = self.DeclareVectorInputPort("actuation", BasicVector(n))
        self._regressor = self.DeclareVectorOutputPort(
            "regressor", BasicVector(n * self._p), self._calc_regressor
        )
        self._torque = self.DeclareVectorOutputPort(
            "torque",
            BasicVector(n),
            lambda c, o: o.SetFromVector(self._actuation.Eval(c)),
            prerequisites_of_calc={self._actuation.ticket()},
        )

    @property
    def num_parameters(self) -> int:
        return self._p

    def get_input_port_estimated_state(self):
        return self._state

    def get_input_port_generalized_acceleration(self):
        return self._acceleration

    def get_input_port_actuation(self):
        return self._actuation

    def get_output_port_regressor(self):
        return self._regressor

    def get_output_port_torque(self):
        return self._torque

    def _calc_regressor(self, context, output):
        x = self._state.Eval(context)
        a = self._acceleration.Eval(context)
        n = self._n
        q = np.ascontiguousarray(x[:n])
        v = np.ascontiguousarray(x[n:])
        if self._dynamic is None:
            code = slotine_li_kernel(q, v, v, a, *self._args)
        else:
            code = acceleration_kernel(q, v, a, *self._args, self._S_all)
        if code != 0:
            output.SetFromVector(np.full(n * self._p, np.nan))  # the estimator holds
            return
        np.take(self._S_all, self._cols, axis=1, out=self._S)
        output.SetFromVector(self._S.ravel())


class FilteredRegressor(LeafSystem):
    r"""The acceleration-free measurement model tau_f = S_f(q, qdot) Phi.

    The momentum form d/dt[(M + I_a) qdot] = tau + C^T qdot - g - f(qdot),
    filtered by 1/(l s + 1) and discretized for zero-order-hold torque as in
    drakeft.dynamics.MomentumFilter (see its docstring for the scheme: trapezoidal
    rule on C^T qdot - g - f, exact ZOH filter of the torque; residual
    |tau_f - S_f Phi| = h^2/12 |d^2/dt^2 (C^T qdot - g - f)|, second order). It
    reads only q, qdot and the applied torque: no acceleration.

    Every ``time_step`` (the control period: the torque must be held constant
    between the block's samples) the update reads (q_k, qdot_k) and the torque
    held over the previous period. In a diagram whose controller updates at the
    same instants this is exactly what ``actuation`` holds when the update runs
    (Drake evaluates all discrete updates of an instant on the pre-update
    state). The first update only anchors the filter; S_f and tau_f start at 0.
    A non-finite sample is skipped and counted (``rejected_count``).

    .. pydrake_system::

        name: FilteredRegressor
        input_ports:
        - estimated_state
        - actuation
        output_ports:
        - regressor
        - torque
        - rejected_count

    - ``estimated_state``: [q; qdot] (rad, rad/s), 2N (measured, or a velocity
      estimate).
    - ``actuation``: applied joint torque (N m), N.
    - ``regressor``: S_f (N x P row-major, units of the regressor), from state.
    - ``torque``: tau_f (N m), from state.
    - ``rejected_count``: skipped samples.

    Args:
        regressor: an InertialRegressor or a DynamicRegressor.
        base_parameters: BaseParameters of that regressor's Phi, or None.
        joint_model: joint terms appended to an InertialRegressor (or None).
        time_constant: l (s), >= 2 time_step.
        time_step: h (s), > 0.
    """

    def __init__(
        self,
        regressor,
        base_parameters=None,
        joint_model: JointModel | None = None,
        *,
        time_constant: float,
        time_step: float,
    ):
        super().__init__()
        model = _model(regressor, joint_model)
        if model is None:
            model = DynamicRegressor(regressor)
        self._filter = MomentumFilter(
            model, base_parameters, time_constant=time_constant, time_step=time_step
        )
        f = self._filter
        n, p = f.num_outputs, f.num_parameters
        self._n, self._p = n, p
        self._h = float(time_step)
        self._state = self.DeclareVectorInputPort("estimated_state", BasicVector(2 * n))
        self._actuation = self.DeclareVectorInputPort("actuation", BasicVector(n))
        self._index = self.DeclareDiscreteState(f.initial_state())
        self.DeclarePeriodicDiscreteUpdateEvent(
            period_sec=self._h, offset_sec=0.0, update=self._update
        )
        xd = {self.xd_ticket()}
        o = 2 + n * p
        self._regressor = self.DeclareVectorOutputPort(
            "regressor",
            BasicVector(n * p),
            lambda c, out: out.SetFromVector(self._x(c)[2:o]),
            prerequisites_of_calc=xd,
        )
        self._torque = self.DeclareVectorOutputPort(
            "torque",
            BasicVector(n),
            lambda c, out: out.SetFromVector(self._x(c)[o : o + n]),
            prerequisites_of_calc=xd,
        )
        self._rejected = self.DeclareVectorOutputPort(
            "rejected_count",
            BasicVector(1),
            lambda c, out: out.SetAtIndex(0, self._x(c)[1]),
            prerequisites_of_calc=xd,
        )
        self._step = f.step_state
        # compile (or load from numba's cache) now, not in the first update
        self._step(f.initial_state(), np.zeros(2 * n), np.zeros(n))

    @property
    def filter(self) -> MomentumFilter:
        return self._filter

    @property
    def num_parameters(self) -> int:
        return self._p

    @property
    def time_step(self) -> float:
        return self._h

    @property
    def time_constant(self) -> float:
        return self._filter.time_constant

    def get_input_port_estimated_state(self):
        return self._state

    def get_input_port_actuation(self):
        return self._actuation

    def get_output_port_regressor(self):
        return self._regressor

    def get_output_port_torque(self):
        return self._torque

    def get_output_port_rejected_count(self):
        return self._rejected

    def _x(self, context):
        return context.get_discrete_state(self._index).get_value()

    def _update(self, context, discrete_state):
        self._step(
            discrete_state.get_mutable_value(self._index),
            self._state.Eval(context),
            self._actuation.Eval(context),
        )
