"""JointFrameChain: the kinematic-parameter regressor of any fixed-base serial
chain of a plant (the joint-frame translations and the tool offset).

Layer: numerics. The compiled pass is drakeft.kernels.dh.frame_chain_kernel.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Frame, PrismaticJoint, RevoluteJoint

from drakeft import models
from drakeft.dynamics import REGRESSOR_RTOL, BaseParameters
from drakeft.kernels.dh import PRISMATIC, REVOLUTE, frame_chain_kernel
from drakeft.kinematics.arrays import as_vector

__all__ = ["JointFrameChain"]


def _frame_name(frame: Frame) -> str:
    return frame.name() if frame.name() else frame.body().name()


class JointFrameChain:
    r"""Kinematic-parameter regressor of a fixed-base serial chain of a plant.

    Let 0 be the base frame and E the end-effector frame. Joint i (i = 1..N, base
    to tip) moves its child frame M_i relative to its parent frame F_i by
    X_{F_i M_i}(q_i): a rotation R(a_i, q_i) about its axis a_i (revolute) or a
    translation a_i q_i (prismatic). Between joints the transforms are fixed: they
    are the URDF joint origins (plus any welds). With their translations

        t_0 = p_{0 F_1} (in 0),  t_i = p_{M_i F_{i+1}} (in M_i),  t_N = p_{M_N E}
        (in M_N, the tool offset),

    and their rotations known, the end-effector position is

        p_0E(q) = sum_k R_{0,k}(q) t_k + sum_{prismatic i} R_{0,F_i}(q) a_i q_i
                = W_full(q) t + x0(q),

    linear in the 3 (N + 1) translations t (the "standard" kinematic parameters).
    They are not all identifiable: a translation along a revolute axis before and
    after the joint only appear as their sum, for example. The columns of W_full,
    stacked over random joint positions, are reduced by
    drakeft.dynamics.BaseParameters (the same SVD-MR as the inertial base
    parameters, eqs. 13-16): theta = [t_alone; t_c + beta t_d] and W(q) = the
    base columns of W_full(q), so that W(q) theta + x0(q) = p_0E(q) for every q.
    The velocity regressor is R(q, qdot) = dW/dt (eq. 3) and v0 = dx0/dt.

    The interface is that of DHChain: ``position_regressor``, ``regressors``,
    ``evaluate`` (unchecked), ``velocity_regressor``, ``velocity_offset``,
    ``jacobian``, ``position``, ``num_joints``, ``num_parameters``,
    ``parameter_names`` and ``theta`` (the true identifiable combinations, m).

    Args:
        plant: a finalized MultibodyPlant whose moving joints (of
            ``model_instance`` or of the whole plant) form a fixed-base serial
            chain of revolute and prismatic joints (lock gripper fingers first).
        base_frame: the frame 0 (name or Frame), fixed to the world.
        end_effector_frame: the frame E (name or Frame), moved by the last joint.
        plant_context: where the fixed transforms (the true t) are read; default
            the plant's default context.
        model_instance: restrict to this model instance's joints (optional).
        num_samples: random joint positions stacked for the reduction (uniform in
            the joint limits, [-pi, pi] or [-1, 1] m where a limit is infinite).
        seed: of those samples.
        rtol: the BaseParameters tolerance.
    """

    def __init__(
        self,
        plant: MultibodyPlant,
        base_frame: str | Frame,
        end_effector_frame: str | Frame,
        plant_context=None,
        model_instance=None,
        num_samples: int = 100,
        seed: int = 0,
        rtol: float = REGRESSOR_RTOL,
    ):
        if not isinstance(plant, MultibodyPlant) or not plant.is_finalized():
            raise ValueError("JointFrameChain needs a finalized MultibodyPlant")
        frames = []
        for label, f in (
            ("base_frame", base_frame),
            ("end_effector_frame", end_effector_frame),
        ):
            if isinstance(f, str):
                if not plant.HasFrameNamed(f):
                    raise ValueError(f"{label}: the plant has no frame named '{f}'")
                f = plant.GetFrameByName(f)
            frames.append(f)
        frame_0, frame_E = frames
        joints = models.serial_chain_joints(plant, model_instance)
        context = (
            plant.CreateDefaultContext() if plant_context is None else plant_context
        )
        n = len(joints)
        moved = set(plant.GetBodiesKinematicallyAffectedBy([j.index() for j in joints]))
        if frame_0.body().index() in moved:
            raise ValueError(
                f"base_frame '{_frame_name(frame_0)}' is on body "
                f"'{frame_0.body().name()}', which the chain moves; use a frame "
                "fixed to the world"
            )
        last = set(plant.GetBodiesKinematicallyAffectedBy([joints[-1].index()]))
        if frame_E.body().index() not in last:
            raise ValueError(
                f"end_effector_frame '{_frame_name(frame_E)}' is not moved by the "
                f"last joint '{joints[-1].name()}'"
            )
        types = np.empty(n, np.int64)
        axes = np.empty((n, 3))
        X_fixed = []
        previous = frame_0
        for i, joint in enumerate(joints):
            if isinstance(joint, RevoluteJoint):
                types[i], axis = REVOLUTE, joint.revolute_axis()
            elif isinstance(joint, PrismaticJoint):
                types[i], axis = PRISMATIC, joint.translation_axis()
            else:  # serial_chain_joints admits only these two
                raise ValueError(f"joint '{joint.name()}' is not revolute or prismatic")
            axes[i] = np.asarray(axis, float) / np.linalg.norm(axis)
            X_fixed.append(
                plant.CalcRelativeTransform(context, previous, joint.frame_on_parent())
            )
            previous = joint.frame_on_child()
        X_fixed.append(plant.CalcRelativeTransform(context, previous, frame_E))
        self._plant = plant
        self._joint_names = tuple(j.name() for j in joints)
        self._position_indices = np.array(
            [j.position_start() for j in joints], dtype=np.int64
        )
        self._velocity_indices = np.array(
            [j.velocity_start() for j in joints], dtype=np.int64
        )
        self._num_plant_positions = plant.num_positions()
        self._num_plant_velocities = plant.num_velocities()
        self._types = types
        self._axes = axes
        self._R_fixed = np.ascontiguousarray(
            np.array([X.rotation().matrix() for X in X_fixed])
        )
        self._X_fixed = tuple(RigidTransform(X) for X in X_fixed)
        t = np.concatenate([X.translation() for X in X_fixed])
        names = []
        for label in [*self._joint_names, _frame_name(frame_E)]:
            names += [f"{label}.x", f"{label}.y", f"{label}.z"]
        self._standard_names = tuple(names)
        self._standard_theta = t

        # Reduction: the full regressor over random joint positions.
        if (
            isinstance(num_samples, bool)
            or int(num_samples) != num_samples
            or num_samples < 1
        ):
            raise ValueError(
                f"num_samples must be a positive integer, got {num_samples!r}"
            )
        lower = np.array(
            [plant.GetPositionLowerLimits()[k] for k in self._position_indices]
        )
        upper = np.array(
            [plant.GetPositionUpperLimits()[k] for k in self._position_indices]
        )
        span = np.where(types == REVOLUTE, np.pi, 1.0)
        lower = np.where(np.isfinite(lower), lower, -span)
        upper = np.where(np.isfinite(upper), upper, span)
        rng = np.random.default_rng(seed)
        all_columns = np.arange(3 * (n + 1), dtype=np.int64)
        zeros = np.zeros(n)
        stacked = np.concatenate(
            [
                frame_chain_kernel(
                    types,
                    axes,
                    self._R_fixed,
                    all_columns,
                    rng.uniform(lower, upper),
                    zeros,
                    False,
                )[0]
                for _ in range(int(num_samples))
            ]
        )
        self._base = BaseParameters(stacked, self._standard_names, rtol)
        self._columns = np.ascontiguousarray(self._base.column_indices.astype(np.int64))
        self._theta = self._base.project(t)
        self._theta.setflags(write=False)

    # ----------------------------------------------------------------- structure
    @property
    def plant(self) -> MultibodyPlant:
        return self._plant

    @property
    def joint_names(self) -> tuple[str, ...]:
        return self._joint_names

    @property
    def position_indices(self) -> np.ndarray:
        """Indices of the chain's joints in the plant's q (base to tip)."""
        return self._position_indices.copy()

    @property
    def velocity_indices(self) -> np.ndarray:
        """Indices of the chain's joints in the plant's v (base to tip)."""
        return self._velocity_indices.copy()

    @property
    def state_indices(self) -> np.ndarray:
        """Indices of [q_chain; qdot_chain] in the plant's state [q; v]."""
        return np.concatenate(
            [self._position_indices, self._num_plant_positions + self._velocity_indices]
        )

    @property
    def num_plant_states(self) -> int:
        """Size of the plant's state [q; v] (the chain may be a slice of it)."""
        return self._num_plant_positions + self._num_plant_velocities

    @property
    def num_joints(self) -> int:
        return self._types.shape[0]

    @property
    def num_parameters(self) -> int:
        """h: the number of identifiable combinations."""
        return self._columns.shape[0]

    @property
    def base_parameters(self) -> BaseParameters:
        """The reduction of the 3 (N + 1) translations (names, beta, counts)."""
        return self._base

    @property
    def standard_names(self) -> tuple[str, ...]:
        """Names of the translations t: "<joint>.x" is the x of joint i's origin,
        measured from the previous joint's child frame (from frame 0 for the
        first joint), in that frame; "<E>.x" is the tool offset."""
        return self._standard_names

    @property
    def standard_theta(self) -> np.ndarray:
        """The translations t (3 (N + 1),), m, as read from the plant."""
        return self._standard_theta.copy()

    @property
    def fixed_transforms(self) -> tuple[RigidTransform, ...]:
        """X_{0 F_1}, X_{M_1 F_2}, ..., X_{M_N E} read from the plant."""
        return self._X_fixed

    @property
    def parameter_names(self) -> list[str]:
        """Names of theta, e.g. "joint2.z + joint3.y" for a combination."""
        return list(self._base.names)

    @property
    def theta(self) -> np.ndarray:
        """The true identifiable combinations of the translations (h,), m."""
        return self._theta

    def project(self, t) -> np.ndarray:
        """theta from a vector of translations t (3 (N + 1),), m."""
        return self._base.project(t)

    # ---------------------------------------------------------------- numerics
    def _check_q(self, q, name="q") -> np.ndarray:
        if (
            type(q) is np.ndarray
            and q.dtype == np.float64
            and q.shape == (self._types.shape[0],)
            and math.isfinite(q.sum())
        ):
            return q
        return as_vector(name, q, self.num_joints)

    def evaluate(self, q, qdot, velocity: bool):
        """(W, x0, R, v0) without input checks (see DHChain.evaluate)."""
        return frame_chain_kernel(
            self._types, self._axes, self._R_fixed, self._columns, q, qdot, velocity
        )

    def position_regressor(self, q) -> tuple[np.ndarray, np.ndarray]:
        """(W, x0) with p_0E = W(q) theta + x0(q); W is 3 x h (m per m)."""
        q = self._check_q(q)
        W, x0, _, _ = self.evaluate(q, q, False)
        return W, x0

    def regressors(self, q, qdot):
        """(W, x0, R, v0) in one pass: p_0E = W theta + x0, pdot_0E = R theta + v0."""
        q = self._check_q(q)
        qdot = self._check_q(qdot, "qdot")
        return self.evaluate(q, qdot, True)

    def velocity_regressor(self, q, qdot) -> np.ndarray:
        """R(q, qdot) = dW/dt (3 x h), pdot_0E = R theta + v0 (eq. 3)."""
        return self.regressors(q, qdot)[2]

    def velocity_offset(self, q, qdot) -> np.ndarray:
        """v0 = d x0/dt (m/s): the prismatic joints' known contribution."""
        return self.regressors(q, qdot)[3]

    def position(self, q, theta=None) -> np.ndarray:
        """End-effector position p_0E in frame 0 (m), with combinations theta."""
        W, x0 = self.position_regressor(q)
        theta = (
            self._theta
            if theta is None
            else as_vector("theta", theta, self.num_parameters)
        )
        return W @ theta + x0

    def jacobian(self, q, theta=None) -> np.ndarray:
        """Translational Jacobian (3 x N) of p_0E w.r.t. q, in frame 0."""
        q = self._check_q(q)
        theta = (
            self._theta
            if theta is None
            else as_vector("theta", theta, self.num_parameters)
        )
        n = self.num_joints
        J = np.empty((3, n))
        for j in range(n):
            e = np.zeros(n)
            e[j] = 1.0
            _, _, R, v0 = self.evaluate(q, e, True)
            J[:, j] = R @ theta + v0
        return J
