"""The joint-term columns (friction, offset, armature) of the dynamic regressor.

Layer: kernels (numpy and numba only). drakeft.dynamics.JointModel chooses the
terms; its ``flags()`` array ``jm`` is read at the JM_* offsets below.
``acceleration_core`` is the acceleration-form regressor with those columns
appended to the Newton-Euler ones of drakeft.kernels.slotine_li.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from drakeft.kernels.slotine_li import OK, ne_core

__all__ = [
    "JM_ARMATURE",
    "JM_COULOMB",
    "JM_OFFSET",
    "JM_VISCOUS",
    "JM_VS",
    "JM_WIDTH",
    "acceleration_core",
    "coulomb_shape",
    "joint_columns",
]

# Flags of the joint terms in the kernels' ``jm`` array.
JM_VISCOUS = 0
JM_COULOMB = 1
JM_OFFSET = 2
JM_ARMATURE = 3
JM_VS = 4  # smoothing velocity of the Coulomb term (0: sign)
JM_WIDTH = 5


@njit(cache=True, inline="always")
def coulomb_shape(v, vs):
    """tanh(v / vs) for vs > 0, sign(v) for vs = 0."""
    if vs > 0.0:
        return np.tanh(v / vs)
    if v > 0.0:
        return 1.0
    if v < 0.0:
        return -1.0
    return 0.0


@njit(cache=True, inline="always")
def joint_columns(v, a, jm, Y, fsign, asign):
    """Columns 10N.. of Y: per enabled term a diagonal N-block, in the order
    viscous (fsign v), Coulomb (fsign phi(v)), offset (fsign), armature (asign a)."""
    n = v.shape[0]
    b = 10 * n
    for i in range(n):
        for c in range(b, Y.shape[1]):
            Y[i, c] = 0.0
    if jm[JM_VISCOUS] != 0.0:
        for i in range(n):
            Y[i, b + i] = fsign * v[i]
        b += n
    if jm[JM_COULOMB] != 0.0:
        for i in range(n):
            Y[i, b + i] = fsign * coulomb_shape(v[i], jm[JM_VS])
        b += n
    if jm[JM_OFFSET] != 0.0:
        for i in range(n):
            Y[i, b + i] = fsign
        b += n
    if jm[JM_ARMATURE] != 0.0:
        for i in range(n):
            Y[i, b + i] = asign * a[i]


@njit(cache=True)
def acceleration_core(q, v, vdot, C, W, YW, jm, Y):
    """Y (N x P) with Y Phi = (M + I_a) vdot + C v + g + f(v): the inertial columns
    from ne_core (which writes only columns < 10N), then the joint terms.
    Returns ne_core's code."""
    code = ne_core(q, v, v, vdot, C, Y, W, YW)
    if code != OK:
        return code
    joint_columns(v, vdot, jm, Y, 1.0, 1.0)
    return OK
