"""The batch least-squares accumulator of a benchmark cell (the regressor and
estimator blocks are drakeft.systems.regressors.AccelerationRegressor and
drakeft.systems.estimators.EstimatorSystem)."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

__all__ = ["BatchLeastSquares"]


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
        start: the samples before this time (s) are left out (0: all; a
            settled window's floor).
    """

    def __init__(
        self,
        num_parameters: int,
        num_outputs: int,
        time_step: float,
        start: float = 0.0,
    ):
        super().__init__()
        p, n = int(num_parameters), int(num_outputs)
        self._n, self._p = n, p
        self._start = float(start)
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
        if context.get_time() < self._start - 1e-9:
            return
        S = self._regressor.Eval(context).reshape(n, p)
        y = self._torque.Eval(context)
        x = discrete_state.get_mutable_value(self._index)
        if np.all(np.isfinite(S)) and np.all(np.isfinite(y)):
            x[: p * p] += (S.T @ S).ravel()
            x[p * p : p * p + p] += S.T @ y
        else:
            x[-1] += 1.0

    def solve(self, context, scaled: bool = False) -> np.ndarray:
        """The least-squares estimate from the accumulated normal equations.
        ``scaled``: with the columns scaled to unit norm first (parameters span
        kg to kg m^2 and N m s: the rank decision then does not depend on
        units, as the dynamic experiment's batch floor)."""
        p = self._p
        x = context.get_discrete_state(self._index).get_value()
        U = x[: p * p].reshape(p, p)
        b = x[p * p : p * p + p]
        if not scaled:
            return np.linalg.lstsq(U, b, rcond=None)[0]
        d = np.sqrt(np.diag(U))
        d[d == 0] = 1.0
        return np.linalg.lstsq(U / np.outer(d, d), b / d, rcond=None)[0] / d
