"""Modified-DH (Craig) kinematics, linear in the DH lengths (paper eqs. 1-3).

DH frame i is reached from frame i-1 by

    X_{i-1,i} = Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta_i) Tz(d_i),
    theta_i = q_i + theta_offset_i.

All rotations depend on q and the twist angles only, so the end-effector position
in DH frame 0 is linear in the lengths L = [a_0, ..., a_{N-1}, d_1, ..., d_N] and in
the tool offset p_NE (expressed in frame N):

    p_0E(q) = sum_i R_{0,i-1} e_x a_{i-1} + R_{0,i} e_z d_i + R_{0,N} p_NE
            = W(q) theta + x0(q),

where theta are the unknown lengths and x0 collects the known ones. The velocity
regressor of eq. (3) is R(q, qdot) = dW/dt: the column of a_{i-1} is
w_{i-1} x (R_{0,i-1} e_x) and the column of d_i is w_i x (R_{0,i} e_z), with
w_i = sum_{j<=i} qdot_j R_{0,j} e_z the angular velocity of frame i.

A second parameterization serves any fixed-base serial chain parsed from a URDF:
:class:`JointFrameChain` takes the translations of the joint frames (the URDF joint
origins) and the tool offset as the unknowns, given the joint rotations, and reduces
them to their identifiable combinations with drakeft.dynamics.BaseParameters (the
SVD machinery of the base inertial parameters). Both chains have the same interface
(position_regressor, regressors, num_parameters, parameter_names, theta), so the
regressor block and the estimators take either. :func:`batch_least_squares` is the
offline floor of any of them on logged data.

Layer: numerics. Imports drakeft.models and drakeft.dynamics. A package: ``dh``
(DHChain), ``frame_chain`` (JointFrameChain), ``batch`` (the offline least
squares), ``baxter`` (Table II) and ``arrays``; the compiled passes are
drakeft.kernels.dh.
"""

from drakeft.kinematics.batch import (
    batch_least_squares,
    batch_ls_final_abs_error,
    position_measurements,
    velocity_unidentifiable,
)
from drakeft.kinematics.baxter import BAXTER_DH, PAPER_TABLE_II_THETA
from drakeft.kinematics.dh import DHChain
from drakeft.kinematics.frame_chain import JointFrameChain

__all__ = [
    "BAXTER_DH",
    "DHChain",
    "JointFrameChain",
    "PAPER_TABLE_II_THETA",
    "batch_least_squares",
    "batch_ls_final_abs_error",
    "position_measurements",
    "velocity_unidentifiable",
]
