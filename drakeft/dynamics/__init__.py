"""Newton-Euler inertial regressors and their reduction to base parameters.

Layer: numerics. Implements Section II-B and III-B.2 of the paper (eqs. 4-6, 13-16).
A package, one idea per module: ``inertial`` (InertialRegressor), ``joint_model``,
``dynamic`` (DynamicRegressor), ``momentum_filter``, ``base`` (BaseParameters),
``checks`` and ``arrays``; the compiled kernels live in drakeft.kernels
(``slotine_li``, ``joint_terms``, ``momentum``, and ``chain`` for the ChainModel).

Conventions (used everywhere in this package):

- The chain has N moving bodies B_1..B_N, one per revolute or prismatic joint,
  ordered base to tip as :func:`drakeft.models.serial_chain_joints` returns them.
  Bodies welded to a moving body ride on it and are lumped into it (for Baxter,
  ``left_hand`` is lumped into ``left_wrist``); bodies welded to the world are
  ignored. q, v, vdot are the joint positions (rad or m), velocities (rad/s or
  m/s) and accelerations (rad/s^2 or m/s^2) in that order.
- Link i contributes the 10 inertial parameters

      Phi_i = [m, m*cx, m*cy, m*cz, Ixx, Ixy, Ixz, Iyy, Iyz, Izz]

  where m is the mass (kg), c = p_BoBcm_B is the centre of mass measured from the
  body origin Bo and expressed in the body frame B (so m*c is in kg m), and the
  inertia entries (kg m^2) are those of I_BBo_B, the rotational inertia about the
  BODY ORIGIN Bo (not the COM) expressed in B. This is exactly the content of
  Drake's ``RigidBody.CalcSpatialInertiaInBodyFrame`` (M_BBo_B), which is why
  tau = S Phi matches ``MultibodyPlant.CalcInverseDynamics``. Phi stacks the
  Phi_i of the links base to tip (10 N entries).
- tau = S(q, v, vdot) Phi = M(q) vdot + C(q, v) v + g(q), with gravity included
  (eq. 6). Joint friction, joint damping and rotor (reflected) inertia are not
  part of InertialRegressor; DynamicRegressor appends them (JointModel) and gives
  the acceleration-free momentum form, MomentumFilter its filtered, sampled
  version (issue 11).

The recursion is written with spatial vectors in body coordinates (Featherstone's
notation, angular part first) and compiled with numba. Its Slotine-Li form is the
polarization of the Newton-Euler quadratic terms: with V_i = J_i v, V_r,i = J_i v_r,

    A_r,i = X_i A_r,i-1 + s_i vdot_r,i + (V_r,i x s_i v_i + V_i x s_i v_r,i) / 2
    f_i   = I_i A_r,i + (V_r,i x* I_i V_i + V_i x* I_i V_r,i) / 2
    tau_i = s_i^T (f_i + sum of the outboard f_j carried to B_i)

This gives C(q, v) v_r = sum_k Gamma_ijk(q) v_k v_r,j with the Christoffel symbols
of M (the unique C that is bilinear-symmetric, C(q, x) y = C(q, y) x), so
Mdot - 2C is skew-symmetric (Property 2). With v_r = v it is the ordinary
Newton-Euler recursion.
"""

from drakeft.dynamics.base import (
    ALONE,
    COMBINED,
    INFORMATION_RTOL,
    REGRESSOR_RTOL,
    UNIDENTIFIABLE,
    BaseParameters,
)
from drakeft.dynamics.checks import check_regressor_and_base
from drakeft.dynamics.dynamic import DynamicRegressor, acceleration_kernel
from drakeft.dynamics.inertial import LINK_PARAMETER_LABELS, InertialRegressor
from drakeft.dynamics.joint_model import JOINT_PARAMETER_LABELS, JointModel
from drakeft.dynamics.momentum_filter import MomentumFilter
from drakeft.kernels.chain import ChainData, ChainModel
from drakeft.kernels.momentum import COMPLEX_STEP
from drakeft.kernels.slotine_li import slotine_li_kernel

__all__ = [
    "ALONE",
    "COMBINED",
    "COMPLEX_STEP",
    "INFORMATION_RTOL",
    "JOINT_PARAMETER_LABELS",
    "LINK_PARAMETER_LABELS",
    "REGRESSOR_RTOL",
    "UNIDENTIFIABLE",
    "BaseParameters",
    "ChainData",
    "ChainModel",
    "DynamicRegressor",
    "InertialRegressor",
    "JointModel",
    "MomentumFilter",
    "acceleration_kernel",
    "check_regressor_and_base",
    "slotine_li_kernel",
]
