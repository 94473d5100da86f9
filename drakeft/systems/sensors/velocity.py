"""Joint velocity from differences of (quantized) positions, through a
first-order low-pass filter.

Layer: systems.
"""

import math

import numpy as np
from pydrake.systems.framework import EventStatus, LeafSystem

from drakeft.systems.sensors.checks import check_num_joints, check_time_step

__all__ = ["VelocityEstimator"]


class VelocityEstimator(LeafSystem):
    r"""Joint velocity from position differences through a first-order filter.

    At every sample t_k = k h (h = ``time_step``):

        d_k = (q_k - q_k-1) / h,
        v_k = a v_k-1 + (1 - a) d_k,     a = exp(-h / tau),

    the exact discretization of tau vdot + v = d for d held over each period,
    so v_k = sum_{j=1..k} a^{k-j} (1 - a) d_j. tau = 0 gives a = 0: the plain
    backward difference. An initialization event sets q_-1 = q_0 and v_0 = 0
    (the arm is taken to start at rest). The estimate is discrete state
    (DeclareStateOutputPort): no direct feedthrough, so it can close a loop. A
    non-finite position is rejected: the state is held and counted.

    The filter delays the estimate by about tau + h/2 (the difference alone by
    h/2); quantized positions give d_k in steps of delta / h.

    .. pydrake_system::

        name: VelocityEstimator
        input_ports:
        - position
        output_ports:
        - estimated_velocity
        - rejected_count

    Args:
        num_joints: N.
        time_step: h (s), > 0.
        time_constant: tau (s), >= 0.
    """

    def __init__(self, num_joints: int, time_step: float, time_constant: float = 0.0):
        super().__init__()
        n = check_num_joints(num_joints)
        self._n = n
        self._h = check_time_step(time_step)
        tau = float(time_constant)
        if not (math.isfinite(tau) and tau >= 0):
            raise ValueError(f"time_constant must be finite and >= 0, got {tau}")
        self._tau = tau
        self._a = math.exp(-self._h / tau) if tau > 0 else 0.0
        self._position = self.DeclareVectorInputPort("position", n)
        self._g_v = self.DeclareDiscreteState(n)
        self._g_q = self.DeclareDiscreteState(n)
        self._g_count = self.DeclareDiscreteState(1)
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)
        self.DeclarePeriodicDiscreteUpdateEvent(self._h, 0.0, self._update)
        self._velocity = self.DeclareStateOutputPort("estimated_velocity", self._g_v)
        self._rejected = self.DeclareStateOutputPort("rejected_count", self._g_count)

    @property
    def time_step(self) -> float:
        return self._h

    @property
    def time_constant(self) -> float:
        return self._tau

    def get_input_port_position(self):
        return self._position

    def get_output_port_estimated_velocity(self):
        return self._velocity

    def get_output_port_rejected_count(self):
        return self._rejected

    def _initialize(self, context, discrete_state):
        q = self._position.Eval(context)
        ok = bool(np.all(np.isfinite(q)))
        discrete_state.get_mutable_vector(self._g_q).SetFromVector(
            q if ok else np.zeros(self._n)
        )
        discrete_state.get_mutable_vector(self._g_v).SetFromVector(np.zeros(self._n))
        discrete_state.get_mutable_vector(self._g_count).SetAtIndex(
            0, 0.0 if ok else 1.0
        )
        return EventStatus.Succeeded()

    def _update(self, context, discrete_state):
        q = self._position.Eval(context)
        if not np.all(np.isfinite(q)):
            count = context.get_discrete_state(self._g_count).GetAtIndex(0)
            discrete_state.get_mutable_vector(self._g_count).SetAtIndex(0, count + 1.0)
            return EventStatus.Succeeded()
        q_last = context.get_discrete_state(self._g_q).value()
        v = context.get_discrete_state(self._g_v).value()
        d = (q - q_last) / self._h
        discrete_state.get_mutable_vector(self._g_v).SetFromVector(
            self._a * v + (1.0 - self._a) * d
        )
        discrete_state.get_mutable_vector(self._g_q).SetFromVector(q)
        return EventStatus.Succeeded()
