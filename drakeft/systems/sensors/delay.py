"""A sampler with a fixed plus a random (jitter) delay.

Layer: systems.
"""

import numpy as np
from pydrake.systems.framework import EventStatus, LeafSystem

from drakeft.systems.sensors.checks import check_seed, check_steps, check_time_step
from drakeft.systems.sensors.noise import seeded_uniform

__all__ = ["SampleDelay"]


class SampleDelay(LeafSystem):
    r"""Samples a signal every h and outputs the sample of d_k periods ago.

        y_k = u_{k - d_k},   d_k = d + j_k,   j_k uniform in {0, ..., J},

    on [t_k, t_k+1), with j_k = floor((J + 1) seeded_uniform(seed, k)) (the
    jitter) and u_i = u_0 for i < 0. J = 0 is a fixed delay of d periods (and
    d = 0 a zero-order-hold sampler). A ring buffer of d + J + 1 samples is
    discrete state; the output depends on the state only. With jitter an older
    sample may follow a newer one (as when a bus delivers out of order).
    Discrete blocks downstream see the sample one period later (Drake updates
    all discrete states at t_k from the values before t_k).

    .. pydrake_system::

        name: SampleDelay
        input_ports:
        - u
        output_ports:
        - y

    Args:
        size: vector size.
        time_step: h (s), > 0.
        delay_steps: d >= 0.
        jitter_steps: J >= 0.
        seed: of the jitter.
    """

    def __init__(
        self,
        size: int,
        time_step: float,
        delay_steps: int = 0,
        jitter_steps: int = 0,
        seed: int = 0,
    ):
        super().__init__()
        n = check_steps("size", size)
        if n < 1:
            raise ValueError(f"size must be >= 1, got {size}")
        self._n = n
        self._h = check_time_step(time_step)
        self._d = check_steps("delay_steps", delay_steps)
        self._j = check_steps("jitter_steps", jitter_steps)
        self._seed = check_seed(seed)
        self._m = self._d + self._j + 1
        self._u = self.DeclareVectorInputPort("u", n)
        # Groups: 0 the output, 1 the ring buffer (m x n), 2 the sample index k.
        self._g_y = self.DeclareDiscreteState(n)
        self._g_buffer = self.DeclareDiscreteState(self._m * n)
        self._g_index = self.DeclareDiscreteState(1)
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)
        self.DeclarePeriodicDiscreteUpdateEvent(self._h, 0.0, self._update)
        self._y = self.DeclareStateOutputPort("y", self._g_y)

    def get_input_port_u(self):
        return self._u

    def get_output_port_y(self):
        return self._y

    def delay(self, k: int) -> int:
        """d_k of sample k (periods)."""
        if self._j == 0:
            return self._d
        return self._d + int((self._j + 1) * seeded_uniform(self._seed, k))

    def _initialize(self, context, discrete_state):
        u = self._u.Eval(context)
        discrete_state.get_mutable_vector(self._g_buffer).SetFromVector(
            np.tile(u, self._m)
        )
        discrete_state.get_mutable_vector(self._g_y).SetFromVector(u)
        # The first update (at t = 0) is sample k = 0.
        discrete_state.get_mutable_vector(self._g_index).SetAtIndex(0, -1.0)
        return EventStatus.Succeeded()

    def _update(self, context, discrete_state):
        k = int(context.get_discrete_state(self._g_index).GetAtIndex(0)) + 1
        buffer = (
            context.get_discrete_state(self._g_buffer).value().reshape(self._m, self._n)
        )
        buffer = buffer.copy()
        buffer[k % self._m] = self._u.Eval(context)
        i = max(k - self.delay(k), 0)
        discrete_state.get_mutable_vector(self._g_buffer).SetFromVector(buffer.ravel())
        discrete_state.get_mutable_vector(self._g_y).SetFromVector(buffer[i % self._m])
        discrete_state.get_mutable_vector(self._g_index).SetAtIndex(0, float(k))
        return EventStatus.Succeeded()
