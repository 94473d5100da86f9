"""The discrete PID baseline as a LeafSystem.

Layer: systems. The law is drakeft.online.controllers.PidBaseline.
"""

from __future__ import annotations

from drakeft.online.controllers.pid import PidBaseline as OnlinePidBaseline
from drakeft.systems.controllers.base import DiscreteJointController

__all__ = ["PidBaseline"]


class PidBaseline(DiscreteJointController):
    r"""A discrete PID joint controller (the paper's PID baseline).

        tau = -Kp e_q - Ki int e_q dt - Kd edot_q,   e_q = q - q_d,

    with the integral accumulated by the rectangle rule at the control period.
    The law is drakeft.online.controllers.PidBaseline. It has no model; its
    ``estimated_parameters`` output is empty and its ``estimator`` input
    (size 0) is unused.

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
        law = OnlinePidBaseline(kp=kp, ki=ki, kd=kd, time_step=time_step)
        self._law = law
        n = law.num_joints
        super().__init__(n, 0, time_step, None, num_extra_state=n)

    @property
    def law(self):
        """The drakeft.online.controllers.PidBaseline this block runs."""
        return self._law

    def _estimator_size(self) -> int:
        return 0

    def _step(self, context, q, v, q_d, v_d, qdd_d, phi, integral):
        tau, integral_next = self._law.step(q, v, q_d, v_d, integral)
        return tau, phi, integral_next
