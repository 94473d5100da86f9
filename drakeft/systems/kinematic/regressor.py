"""KinematicRegressor: the kinematic regressors W, x0 and R of a chain (eqs. 1-3).

Layer: systems. Imports numerics (drakeft.kinematics) only.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from drakeft.kinematics import DHChain, JointFrameChain

__all__ = ["KinematicRegressor"]


class KinematicRegressor(LeafSystem):
    r"""Evaluates the kinematic regressors of a chain at the joint state (eqs. 1-3).

        x = W(q) theta + x0(q),   xdot = R(q, qdot) theta + v0(q, qdot),

    with R = dW/dt (eq. 3) and theta the chain's unknowns: the DH lengths of a
    DHChain, or the identifiable combinations of joint-origin translations of a
    JointFrameChain (any URDF arm). Stateless, direct feedthrough from
    ``estimated_state``.

    .. pydrake_system::

        name: KinematicRegressor
        input_ports:
        - estimated_state
        output_ports:
        - position_regressor
        - velocity_regressor

    ``estimated_state`` is [q; qdot] (rad, rad/s): for a DHChain the chain's N
    joints; for a JointFrameChain the whole plant state (size nq + nv, as output
    by the MultibodyPlant), from which the chain's joints are taken by their
    plant indices (so a plant with two arms works). ``position_regressor`` is the
    augmented W_a = [W, x0] (3 x (h+1), row-major, m) so that x = W_a [theta; 1];
    ``velocity_regressor`` is R (3 x h, row-major, m/s per m).

    Args:
        chain: a DHChain or a JointFrameChain (h unknowns).
    """

    def __init__(self, chain: DHChain | JointFrameChain):
        super().__init__()
        if not isinstance(chain, DHChain | JointFrameChain):
            raise ValueError(
                "chain must be a DHChain or a JointFrameChain, got "
                f"{type(chain).__name__}"
            )
        self._chain = chain
        n = chain.num_joints
        h = chain.num_parameters
        self._n = n
        self._h = h
        if isinstance(chain, DHChain):
            size = 2 * n
            # Slices, not index arrays: a view instead of a copy per call.
            self._q_index = slice(0, n)
            self._v_index = slice(n, 2 * n)
        else:
            size = chain.num_plant_states
            index = chain.state_indices
            self._q_index = index[:n]
            self._v_index = index[n:]
        self._evaluate = chain.evaluate
        self._Wa = np.zeros((3, h + 1))
        self._estimated_state = self.DeclareVectorInputPort("estimated_state", size)
        self._position_regressor = self.DeclareVectorOutputPort(
            "position_regressor", BasicVector(3 * (h + 1)), self._calc_position
        )
        self._velocity_regressor = self.DeclareVectorOutputPort(
            "velocity_regressor", BasicVector(3 * h), self._calc_velocity
        )

    @property
    def chain(self) -> DHChain | JointFrameChain:
        return self._chain

    def get_input_port_estimated_state(self):
        return self._estimated_state

    def get_output_port_position_regressor(self):
        return self._position_regressor

    def get_output_port_velocity_regressor(self):
        return self._velocity_regressor

    def _calc_position(self, context, output):
        x = self._estimated_state.Eval(context)
        q = x[self._q_index]
        W, x0, _, _ = self._evaluate(q, q, False)
        Wa = self._Wa
        Wa[:, : self._h] = W
        Wa[:, self._h] = x0
        output.SetFromVector(Wa.ravel())

    def _calc_velocity(self, context, output):
        x = self._estimated_state.Eval(context)
        _, _, R, _ = self._evaluate(x[self._q_index], x[self._v_index], True)
        output.SetFromVector(R.ravel())
