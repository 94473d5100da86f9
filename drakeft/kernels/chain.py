"""The chain model and data of the Newton-Euler kernels, named as Pinocchio does.

Layer: kernels (numpy only here). A ``ChainModel`` is what
``slotine_li_kernel(q, v, v_r, vdot_r, C, S, W, YW)`` takes besides the state
and the output: the constant chain table C (row i: joint i at the C_* offsets
of drakeft.kernels.slotine_li; row N: the world's spatial acceleration) and the
real workspaces W, YW it writes on every call. ``chain_model`` builds it from
plain arrays, without Drake (drakeft.dynamics.InertialRegressor reads those
arrays from a MultibodyPlant). ``ChainData`` is the complex per-call workspace
of the momentum kernel (drakeft.kernels.momentum.momentum_core).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from drakeft.kernels.slotine_li import (
    C_AXIS,
    C_PMB,
    C_PPF,
    C_RMB,
    C_RPF,
    C_S,
    C_TYPE,
    C_WIDTH,
    REVOLUTE,
    W_WIDTH,
)

__all__ = [
    "C_GRAVITY",
    "ChainData",
    "ChainModel",
    "chain_data",
    "chain_model",
    "gravity_negated",
]

#: Row N of C, columns C_GRAVITY:C_GRAVITY + 3: the world's linear acceleration
#: -g (its angular part, columns 0:3, is zero).
C_GRAVITY = 3


class ChainModel(NamedTuple):
    """The arguments of the Newton-Euler kernel besides the state and output.

    A tuple, so ``C, W, YW = model`` unpacks it. W and YW are scratch that every
    kernel call overwrites: a ChainModel is shared by the objects that hold it,
    not by threads.
    """

    #: (N + 1, C_WIDTH) read-only chain table (joint rows, then gravity).
    C: np.ndarray
    #: (N + 1, W_WIDTH) real workspace.
    W: np.ndarray
    #: (N, 6, 10) real workspace (the link regressors).
    YW: np.ndarray

    @property
    def num_joints(self) -> int:
        return self.C.shape[0] - 1


class ChainData(NamedTuple):
    """The complex workspace of the momentum kernel (one complex-step call of
    the Newton-Euler kernel): ``momentum_core(q, v, Cn, *data, jm, Yp, Yc)``."""

    Wc: np.ndarray  # (N + 1, W_WIDTH)
    YWc: np.ndarray  # (N, 6, 10)
    Sc: np.ndarray  # (N, 10 N): the complex regressor
    qc: np.ndarray  # (N,): q + i eps v
    zc: np.ndarray  # (N,): -i v / eps
    vc: np.ndarray  # (N,): i v


def chain_model(joint_types, axes, R_PF, p_PF, R_MB, p_MB, gravity) -> ChainModel:
    """The ChainModel of a serial chain given as arrays (N joints, base to tip).

    Args:
        joint_types: (N,) REVOLUTE or PRISMATIC (drakeft.kernels.slotine_li).
        axes: (N, 3) unit joint axes, in the joint's frames F (= M).
        R_PF, p_PF: (N, 3, 3), (N, 3): pose of joint i's parent frame F in the
            previous moving body (the world for i = 0), m.
        R_MB, p_MB: (N, 3, 3), (N, 3): pose of body B_i in joint i's child frame M.
        gravity: (3,) gravity in the world frame, m/s^2.
    """
    jtype = np.asarray(joint_types)
    axis = np.asarray(axes, dtype=float)
    n = jtype.shape[0]
    g_W = np.asarray(gravity, float)
    # Motion subspace s_i in B: revolute (axis_B, p_BM x axis_B), prismatic
    # (0, axis_B), with axis_B = R_BM axis and p_BM = -R_BM p_MB.
    s = np.zeros((n, 6))
    for i in range(n):
        axis_B = R_MB[i].T @ axis[i]
        if jtype[i] == REVOLUTE:
            s[i, :3] = axis_B
            s[i, 3:] = np.cross(-R_MB[i].T @ p_MB[i], axis_B)
        else:
            s[i, 3:] = axis_B
    C = np.zeros((n + 1, C_WIDTH))
    C[:n, C_TYPE] = jtype
    C[:n, C_AXIS : C_AXIS + 3] = axis
    C[:n, C_RPF : C_RPF + 9] = np.reshape(R_PF, (n, 9))
    C[:n, C_PPF : C_PPF + 3] = p_PF
    C[:n, C_RMB : C_RMB + 9] = np.reshape(R_MB, (n, 9))
    C[:n, C_PMB : C_PMB + 3] = p_MB
    C[:n, C_S : C_S + 6] = s
    C[n, C_GRAVITY : C_GRAVITY + 3] = -g_W  # the world's spatial acceleration (0, -g)
    C.setflags(write=False)
    return ChainModel(C, np.zeros((n + 1, W_WIDTH)), np.zeros((n, 6, 10)))


def gravity_negated(C: np.ndarray) -> np.ndarray:
    """A read-only copy of the chain table C with its gravity row negated (the
    momentum kernel's Cn)."""
    n = C.shape[0] - 1
    Cn = C.copy()
    Cn[n, :] = -C[n, :]
    Cn.setflags(write=False)
    return Cn


def chain_data(model: ChainModel) -> ChainData:
    """A fresh, zeroed complex ChainData for ``model``'s chain."""
    n = model.num_joints
    return ChainData(
        np.zeros(model.W.shape, dtype=complex),
        np.zeros(model.YW.shape, dtype=complex),
        np.zeros((n, 10 * n), dtype=complex),
        np.zeros(n, dtype=complex),
        np.zeros(n, dtype=complex),
        np.zeros(n, dtype=complex),
    )
