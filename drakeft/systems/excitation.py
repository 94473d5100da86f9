"""A periodic Fourier-series excitation trajectory as a Drake source system."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from drakeft.excitation import FourierExcitation

__all__ = ["FourierTrajectorySource"]


class FourierTrajectorySource(LeafSystem):
    r"""Outputs a band-limited periodic joint reference q_d(t) and its derivatives.

    The reference is the Swevers-type Fourier series of
    `drakeft.excitation.FourierExcitation` (the paper's [15], Section V-B):

        qdot_d,i(t) = sum_l a_il cos(omega_f l t) + b_il sin(omega_f l t),

    with q_d and qddot_d its exact integral and derivative. It is a pure
    function of the context time, so it has no state.

    .. pydrake_system::

        name: FourierTrajectorySource
        output_ports:
        - desired_state
        - desired_acceleration

    ``desired_state`` is [q_d; qdot_d] (rad, rad/s), ``desired_acceleration`` is
    qddot_d (rad/s^2).

    Args:
        excitation: the trajectory coefficients (N joints).
    """

    def __init__(self, excitation: FourierExcitation):
        super().__init__()
        if not isinstance(excitation, FourierExcitation):
            raise ValueError(
                f"excitation must be a FourierExcitation, got {type(excitation)}"
            )
        self._excitation = excitation
        self._memo = (None, None)  # (time, (q, qd, qdd)): both ports at one time
        n = excitation.num_joints
        self._desired_state = self.DeclareVectorOutputPort(
            "desired_state", BasicVector(2 * n), self._calc_state
        )
        self._desired_acceleration = self.DeclareVectorOutputPort(
            "desired_acceleration", BasicVector(n), self._calc_acceleration
        )

    @property
    def excitation(self) -> FourierExcitation:
        return self._excitation

    def get_output_port_desired_state(self):
        return self._desired_state

    def get_output_port_desired_acceleration(self):
        return self._desired_acceleration

    def _evaluate(self, t):
        if self._memo[0] != t:
            self._memo = (t, self._excitation.evaluate(t))
        return self._memo[1]

    def _calc_state(self, context, output):
        q, qd, _ = self._evaluate(context.get_time())
        output.SetFromVector(np.concatenate([q, qd]))

    def _calc_acceleration(self, context, output):
        _, _, qdd = self._evaluate(context.get_time())
        output.SetFromVector(qdd)
