"""Diagram blocks of a benchmark cell: the regressor -> estimator chain and a batch
least-squares accumulator.

The regressor and estimator blocks are those of drakeft.systems.regressors and
drakeft.systems.estimators (the handbook's shared interfaces) when they are
installed; until they land on this branch, the minimal blocks below stand in,
with the same names, constructor arguments and ports.
"""

from __future__ import annotations

import math
import time

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

__all__ = ["AccelerationRegressor", "BatchLeastSquares", "EstimatorSystem"]


class _AccelerationRegressor(LeafSystem):
    r"""S_r(q, qdot, qddot) (eq. 6, reduced by eq. 16) and the torque it explains.

    .. pydrake_system::

        name: AccelerationRegressor
        input_ports:
        - estimated_state
        - generalized_acceleration
        - actuation
        output_ports:
        - regressor
        - torque

    ``regressor`` is S_r flattened row-major (N x P), ``torque`` the
    ``actuation`` input (N m), passed through.

    Args:
        regressor: drakeft.dynamics.InertialRegressor.
        base_parameters: drakeft.dynamics.BaseParameters, or None (all 10 N).
    """

    def __init__(self, regressor, base_parameters=None):
        super().__init__()
        n = int(regressor.num_joints)
        self._reg = regressor
        self._base = base_parameters
        p = base_parameters.num_base if base_parameters is not None else 10 * n
        self._n, self._p = n, p
        self._cols = (
            np.asarray(base_parameters.column_indices)
            if base_parameters is not None
            else np.arange(10 * n)
        )
        self._S = np.empty((n, 10 * n))
        self._state = self.DeclareVectorInputPort("estimated_state", BasicVector(2 * n))
        self._accel = self.DeclareVectorInputPort(
            "generalized_acceleration", BasicVector(n)
        )
        self._actuation = self.DeclareVectorInputPort("actuation", BasicVector(n))
        self._regressor = self.DeclareVectorOutputPort(
            "regressor", BasicVector(n * p), self._calc_regressor
        )
        self._torque = self.DeclareVectorOutputPort(
            "torque",
            BasicVector(n),
            lambda c, o: o.SetFromVector(self._actuation.Eval(c)),
        )

    @property
    def num_parameters(self) -> int:
        return self._p

    def get_input_port_estimated_state(self):
        return self._state

    def get_input_port_generalized_acceleration(self):
        return self._accel

    def get_input_port_actuation(self):
        return self._actuation

    def get_output_port_regressor(self):
        return self._regressor

    def get_output_port_torque(self):
        return self._torque

    def _calc_regressor(self, context, output):
        n = self._n
        x = np.ascontiguousarray(self._state.Eval(context))
        a = np.ascontiguousarray(self._accel.Eval(context))
        q, v = x[:n].copy(), x[n:].copy()
        self._reg.slotine_li_unchecked(q, v, v, a, self._S)
        output.SetFromVector(self._S[:, self._cols].ravel())


class _EstimatorSystem(LeafSystem):
    r"""Runs an online estimator (handbook protocol) at a fixed period.

    .. pydrake_system::

        name: EstimatorSystem
        input_ports:
        - regressor
        - torque
        output_ports:
        - estimated_parameters
        - excitation
        - status

    Args:
        estimator: an object of the drakeft.online protocol.
        time_step: h (s), > 0.
    """

    def __init__(self, estimator, time_step: float):
        super().__init__()
        if not (math.isfinite(time_step) and time_step > 0):
            raise ValueError(f"time_step must be finite and > 0, got {time_step!r}")
        self._estimator = estimator
        self._h = float(time_step)
        n, p = estimator.num_outputs, estimator.num_parameters
        self._n, self._p = n, p
        x0 = estimator.initial_state()
        self._regressor = self.DeclareVectorInputPort("regressor", BasicVector(n * p))
        self._torque = self.DeclareVectorInputPort("torque", BasicVector(n))
        self._state_index = self.DeclareDiscreteState(x0)
        self._estimate_index = self.DeclareDiscreteState(
            np.array(estimator.estimate(x0))
        )
        self.DeclarePeriodicDiscreteUpdateEvent(
            period_sec=self._h, offset_sec=0.0, update=self._update
        )
        xd = {self.xd_ticket()}
        self._estimated_parameters = self.DeclareStateOutputPort(
            "estimated_parameters", self._estimate_index
        )
        self._excitation = self.DeclareVectorOutputPort(
            "excitation",
            BasicVector(1),
            lambda c, o: o.SetAtIndex(0, estimator.excitation(self._x(c))),
            prerequisites_of_calc=xd,
        )
        self._status = self.DeclareVectorOutputPort(
            "status",
            BasicVector(1),
            lambda c, o: o.SetAtIndex(0, float(estimator.rejected(self._x(c)))),
            prerequisites_of_calc=xd,
        )
        self.timing = {"update": 0.0, "calls": 0}

    def get_input_port_regressor(self):
        return self._regressor

    def get_input_port_torque(self):
        return self._torque

    def get_output_port_estimated_parameters(self):
        return self._estimated_parameters

    def get_output_port_excitation(self):
        return self._excitation

    def get_output_port_status(self):
        return self._status

    def estimator_state(self, context) -> np.ndarray:
        return self._x(context)

    def _x(self, context):
        return context.get_discrete_state(self._state_index).get_value()

    def _update(self, context, discrete_state):
        S = np.ascontiguousarray(self._regressor.Eval(context)).reshape(
            self._n, self._p
        )
        y = np.ascontiguousarray(self._torque.Eval(context))
        x = discrete_state.get_mutable_value(self._state_index)
        t0 = time.perf_counter()
        self._estimator.step(x, self._h, S, y)
        self.timing["update"] += time.perf_counter() - t0
        self.timing["calls"] += 1
        discrete_state.get_mutable_value(self._estimate_index)[:] = (
            self._estimator.estimate(x)
        )


class BatchLeastSquares(LeafSystem):
    r"""Accumulates U = sum_k S_k^T S_k and b = sum_k S_k^T y_k at a fixed period
    (the same samples an estimator with that period sees); the batch
    least-squares estimate of the run is U^+ b (``solve``).

    .. pydrake_system::

        name: BatchLeastSquares
        input_ports:
        - regressor
        - torque

    Args:
        num_parameters: P. num_outputs: N. time_step: h (s), > 0.
    """

    def __init__(self, num_parameters: int, num_outputs: int, time_step: float):
        super().__init__()
        p, n = int(num_parameters), int(num_outputs)
        self._n, self._p = n, p
        self._regressor = self.DeclareVectorInputPort("regressor", BasicVector(n * p))
        self._torque = self.DeclareVectorInputPort("torque", BasicVector(n))
        self._index = self.DeclareDiscreteState(p * p + p + 1)
        self.DeclarePeriodicDiscreteUpdateEvent(
            period_sec=float(time_step), offset_sec=0.0, update=self._update
        )

    def get_input_port_regressor(self):
        return self._regressor

    def get_input_port_torque(self):
        return self._torque

    def _update(self, context, discrete_state):
        p, n = self._p, self._n
        S = self._regressor.Eval(context).reshape(n, p)
        y = self._torque.Eval(context)
        x = discrete_state.get_mutable_value(self._index)
        if np.all(np.isfinite(S)) and np.all(np.isfinite(y)):
            x[: p * p] += (S.T @ S).ravel()
            x[p * p : p * p + p] += S.T @ y
        else:
            x[-1] += 1.0

    def solve(self, context) -> np.ndarray:
        """The least-squares estimate from the accumulated normal equations."""
        p = self._p
        x = context.get_discrete_state(self._index).get_value()
        U = x[: p * p].reshape(p, p)
        b = x[p * p : p * p + p]
        return np.linalg.lstsq(U, b, rcond=None)[0]


try:  # the shared blocks (signals developer), when present
    from drakeft.systems.estimators import EstimatorSystem
except ImportError:  # pragma: no cover - depends on the branch
    EstimatorSystem = _EstimatorSystem
try:
    from drakeft.systems.regressors import AccelerationRegressor
except ImportError:  # pragma: no cover
    AccelerationRegressor = _AccelerationRegressor
