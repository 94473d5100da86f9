"""The joint-term feedforward (27f) as a LeafSystem.

Layer: systems. The law is drakeft.online.controllers.JointTermFeedforward.
"""

from __future__ import annotations

from pydrake.systems.framework import BasicVector, LeafSystem

from drakeft.online.controllers.checks import check_scalar
from drakeft.online.controllers.joint_terms import (
    JointTermFeedforward as OnlineJointTermFeedforward,
)

__all__ = ["JointTermFeedforward"]


class JointTermFeedforward(LeafSystem):
    r"""The joint-term feedforward (27f) from the estimator's estimate.

        tau_f = f_v qdot_r + f_c phi(qdot_r) + f_o + I_a qddot_r,

    with the estimator's joint-term estimates (friction, armature) and phi the
    model's Coulomb smoothing; see drakeft.online.controllers.JointTermFeedforward
    for the law and the stability argument. Sampled like the controllers here:
    at every period ``time_step`` (offset 0, the controller's instants) it
    computes tau_f from the inputs and holds it in discrete state, so the sum
    with the controller's actuation is held over the same interval and the
    block has no direct feedthrough.

    .. pydrake_system::

        name: JointTermFeedforward
        input_ports:
        - estimated_state
        - desired_state
        - desired_acceleration
        - estimator
        output_ports:
        - actuation

    Args:
        model: the estimator's drakeft.dynamics.DynamicRegressor.
        base_parameters: its BaseParameters, or None.
        lambda_: lambda of (25) (1/s), > 0.
        time_step: control period h (s), > 0.
    """

    def __init__(self, model, base_parameters=None, *, lambda_, time_step=1e-3):
        super().__init__()
        law = OnlineJointTermFeedforward(model, base_parameters, lambda_=lambda_)
        self._law = law
        n = law.num_joints
        self._n = n
        self._h = check_scalar("time_step", time_step)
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
            "estimator", BasicVector(law.num_estimate)
        )
        self._tau_index = self.DeclareDiscreteState(n)
        self.DeclarePeriodicDiscreteUpdateEvent(
            period_sec=self._h, offset_sec=0.0, update=self._update
        )
        self._actuation = self.DeclareStateOutputPort("actuation", self._tau_index)

    @property
    def law(self):
        return self._law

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

    def _update(self, context, discrete_state):
        n = self._n
        x = self._estimated_state.Eval(context)
        xd = self._desired_state.Eval(context)
        tau = self._law.torque(
            x[:n],
            x[n:],
            xd[:n],
            xd[n:],
            self._desired_acceleration.Eval(context),
            self._estimator.Eval(context),
        )
        discrete_state.get_mutable_value(self._tau_index)[:] = tau
