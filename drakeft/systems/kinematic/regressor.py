"""KinematicRegressor: the kinematic regressors W, x0 and R of a chain (eqs. 1-3).

PositionRegressorSampler computes the block's ``position_regressor`` W_a from a
state vector; KinematicFilter(chain=...) uses it to read the joint state
directly (one Python call per step less than regressor + filter).

Layer: systems. Imports numerics (drakeft.kinematics) only.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from drakeft.kinematics import DHChain, JointFrameChain

__all__ = ["KinematicRegressor", "PositionRegressorSampler"]


class PositionRegressorSampler:
    """W_a = [W, x0] (3 x (h+1), row-major, m) of a chain from its state vector.

    ``state_size`` is that of KinematicRegressor's ``estimated_state``: 2N for a
    DHChain, the whole plant state for a JointFrameChain (its joints are taken
    by their plant indices). The returned array is a buffer of this object,
    overwritten by the next call.

    Args:
        chain: a DHChain or a JointFrameChain (h unknowns).
    """

    def __init__(self, chain: DHChain | JointFrameChain):
        if not isinstance(chain, DHChain | JointFrameChain):
            raise ValueError(
                "chain must be a DHChain or a JointFrameChain, got "
                f"{type(chain).__name__}"
            )
        self.chain = chain
        n = chain.num_joints
        h = chain.num_parameters
        self.num_parameters = h
        if isinstance(chain, DHChain):
            self.state_size = 2 * n
            # Slices, not index arrays: a view instead of a copy per call.
            self.q_index = slice(0, n)
            self.v_index = slice(n, 2 * n)
        else:
            self.state_size = chain.num_plant_states
            index = chain.state_indices
            self.q_index = index[:n]
            self.v_index = index[n:]
        self._evaluate = chain.evaluate
        self._Wa = np.zeros((3, h + 1))
        self._flat = self._Wa.ravel()

    def __call__(self, x) -> np.ndarray:
        """vec(W_a) (3 (h+1),) at the state x."""
        q = x[self.q_index]
        W, x0, _, _ = self._evaluate(q, q, False)
        Wa = self._Wa
        Wa[:, : self.num_parameters] = W
        Wa[:, self.num_parameters] = x0
        return self._flat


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
        self._sampler = PositionRegressorSampler(chain)
        self._chain = chain
        self._n = chain.num_joints
        self._h = h = chain.num_parameters
        self._q_index = self._sampler.q_index
        self._v_index = self._sampler.v_index
        self._evaluate = chain.evaluate
        self._estimated_state = self.DeclareVectorInputPort(
            "estimated_state", self._sampler.state_size
        )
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
        output.SetFromVector(self._sampler(self._estimated_state.Eval(context)))

    def _calc_velocity(self, context, output):
        x = self._estimated_state.Eval(context)
        _, _, R, _ = self._evaluate(x[self._q_index], x[self._v_index], True)
        output.SetFromVector(R.ravel())
