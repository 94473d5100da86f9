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

Layer: numerics. Imports drakeft.models and drakeft.dynamics.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numba import njit
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Frame, PrismaticJoint, RevoluteJoint

from drakeft import models
from drakeft.dynamics import REGRESSOR_RTOL, BaseParameters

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


def _as_vector(name: str, value, n: int) -> np.ndarray:
    if np.iscomplexobj(value):
        raise ValueError(f"{name} must be real, got a complex array")
    try:
        v = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be {n} numbers, got {str(value)[:80]}") from None
    if v.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {v.shape}")
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{name} has non-finite entries: {v}")
    return v


@njit(cache=True)
def _dh_kernel(alpha, theta_offset, lengths, tool, unknown, known, q, qdot, velocity):
    """One pass over the chain: W (3 x h), x0 (3,), and if velocity, R (3 x h), v0.

    Scalar loops compiled by numba (the numpy version cost ~330 us per call).
    Columns of the full length regressor: a_{i-1} -> R_{0,i-1} e_x,
    d_i -> R_{0,i} e_z; their time derivatives are w_{i-1} x (.) and w_i x (.).
    """
    n = alpha.shape[0]
    WL = np.zeros((3, 2 * n))
    RL = np.zeros((3, 2 * n))
    R = np.eye(3)
    w = np.zeros(3)
    for i in range(n):
        # a_{i-1} column: x axis of frame i-1 (R before this row's rotation).
        for r in range(3):
            WL[r, i] = R[r, 0]
        if velocity:
            RL[0, i] = w[1] * R[2, 0] - w[2] * R[1, 0]
            RL[1, i] = w[2] * R[0, 0] - w[0] * R[2, 0]
            RL[2, i] = w[0] * R[1, 0] - w[1] * R[0, 0]
        ca = math.cos(alpha[i])
        sa = math.sin(alpha[i])
        th = q[i] + theta_offset[i]
        ct = math.cos(th)
        st = math.sin(th)
        # R <- R Rx(alpha) Rz(theta); Rx Rz = [[ct,-st,0],[ca st, ca ct,-sa],
        # [sa st, sa ct, ca]].
        for r in range(3):
            r0 = R[r, 0]
            r1 = R[r, 1]
            r2 = R[r, 2]
            R[r, 0] = r0 * ct + r1 * ca * st + r2 * sa * st
            R[r, 1] = -r0 * st + r1 * ca * ct + r2 * sa * ct
            R[r, 2] = -r1 * sa + r2 * ca
        for r in range(3):
            WL[r, n + i] = R[r, 2]
        if velocity:
            for r in range(3):
                w[r] += qdot[i] * R[r, 2]
            RL[0, n + i] = w[1] * R[2, 2] - w[2] * R[1, 2]
            RL[1, n + i] = w[2] * R[0, 2] - w[0] * R[2, 2]
            RL[2, n + i] = w[0] * R[1, 2] - w[1] * R[0, 2]
    h = unknown.shape[0]
    W = np.empty((3, h))
    Rv = np.zeros((3, h))
    for j in range(h):
        for r in range(3):
            W[r, j] = WL[r, unknown[j]]
            Rv[r, j] = RL[r, unknown[j]]
    pt = np.zeros(3)
    for r in range(3):
        pt[r] = R[r, 0] * tool[0] + R[r, 1] * tool[1] + R[r, 2] * tool[2]
    x0 = pt.copy()
    v0 = np.zeros(3)
    if velocity:
        v0[0] = w[1] * pt[2] - w[2] * pt[1]
        v0[1] = w[2] * pt[0] - w[0] * pt[2]
        v0[2] = w[0] * pt[1] - w[1] * pt[0]
    for j in range(known.shape[0]):
        k = known[j]
        for r in range(3):
            x0[r] += WL[r, k] * lengths[k]
            v0[r] += RL[r, k] * lengths[k]
    return W, x0, Rv, v0


@dataclass(frozen=True)
class DHChain:
    """A serial chain of revolute joints in modified-DH (Craig) form.

    Attributes:
        alpha: twist alpha_{i-1} of each row i = 1..N (rad).
        a: length a_{i-1} of each row (m).
        d: offset d_i of each row (m).
        theta_offset: joint angle at q_i = 0, theta_i = q_i + theta_offset_i (rad).
        unknown: indices into the length vector L = [a_0..a_{N-1}, d_1..d_N] of
            the lengths to be estimated (theta). Index i < N is a_i; index N + i is
            d_{i+1}.
        tool: end-effector offset from DH frame N, in frame N (m).
    """

    alpha: np.ndarray
    a: np.ndarray
    d: np.ndarray
    theta_offset: np.ndarray
    unknown: tuple[int, ...]
    tool: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self):
        n = np.asarray(self.alpha).shape
        if len(n) != 1 or n[0] < 1:
            raise ValueError(f"alpha must be a non-empty 1-D array, got shape {n}")
        n = n[0]
        for name in ("alpha", "a", "d", "theta_offset"):
            value = getattr(self, name)
            if np.asarray(value).shape != (n,):
                raise ValueError(
                    f"DH data has inconsistent lengths: alpha has {n} rows but "
                    f"{name} has shape {np.asarray(value).shape}"
                )
            object.__setattr__(self, name, _as_vector(name, value, n))
            getattr(self, name).setflags(write=False)
        object.__setattr__(self, "tool", _as_vector("tool", self.tool, 3))
        self.tool.setflags(write=False)
        try:
            raw = tuple(self.unknown)
        except TypeError:
            raise ValueError(
                f"unknown must be a sequence of indices, got {self.unknown!r}"
            ) from None
        bad = [
            i
            for i in raw
            if isinstance(i, bool | np.bool_) or not isinstance(i, int | np.integer)
        ]
        if bad:
            raise ValueError(f"unknown indices must be integers, got {bad}")
        unknown = tuple(int(i) for i in raw)
        if len(set(unknown)) != len(unknown):
            raise ValueError(f"unknown has repeated indices: {unknown}")
        bad = [i for i in unknown if not 0 <= i < 2 * n]
        if bad:
            raise ValueError(f"unknown indices {bad} are outside 0..{2 * n - 1}")
        object.__setattr__(self, "unknown", unknown)

    # ----------------------------------------------------------------- structure
    @property
    def num_joints(self) -> int:
        return self.alpha.shape[0]

    @property
    def num_parameters(self) -> int:
        return len(self.unknown)

    @property
    def lengths(self) -> np.ndarray:
        """All lengths L = [a_0..a_{N-1}, d_1..d_N] (m)."""
        return np.concatenate([self.a, self.d])

    @property
    def length_names(self) -> list[str]:
        n = self.num_joints
        return [f"a{i}" for i in range(n)] + [f"d{i + 1}" for i in range(n)]

    @property
    def theta(self) -> np.ndarray:
        """The chain's own values of its unknown lengths (m)."""
        return self.lengths[list(self.unknown)]

    @property
    def parameter_names(self) -> list[str]:
        names = self.length_names
        return [names[i] for i in self.unknown]

    # ---------------------------------------------------------------- numerics
    def _check_q(self, q, name="q") -> np.ndarray:
        # Fast path for the per-step calls of the simulation blocks.
        if (
            type(q) is np.ndarray
            and q.dtype == np.float64
            and q.shape == (self.alpha.shape[0],)
            and math.isfinite(q.sum())
        ):
            return q
        return _as_vector(name, q, self.num_joints)

    def _frames(self, q):
        """R_{0,i-1} e_x (for a_{i-1}), R_{0,i} e_z (for d_i), R_{0,N}; i = 1..N."""
        n = self.num_joints
        theta = q + self.theta_offset
        ca, sa = np.cos(self.alpha), np.sin(self.alpha)
        ct, st = np.cos(theta), np.sin(theta)
        R = np.eye(3)
        col_a = np.empty((n, 3))
        col_d = np.empty((n, 3))
        for i in range(n):
            # The a_{i-1} translation is along x of frame i-1 (Rx leaves e_x).
            col_a[i] = R[:, 0]
            # R_{i-1,i} = Rx(alpha) Rz(theta).
            Ri = np.array(
                [
                    [ct[i], -st[i], 0.0],
                    [ca[i] * st[i], ca[i] * ct[i], -sa[i]],
                    [sa[i] * st[i], sa[i] * ct[i], ca[i]],
                ]
            )
            R = R @ Ri
            col_d[i] = R[:, 2]
        return col_a, col_d, R

    def _full_position_regressor(self, q):
        """W_L (3 x 2N) with p = W_L L + R_{0N} tool, and R_{0N}."""
        col_a, col_d, R_0N = self._frames(q)
        return np.concatenate([col_a, col_d]).T, R_0N

    def position(self, q, theta=None) -> np.ndarray:
        """End-effector position p_0E in DH frame 0 (m), with unknowns theta."""
        W, x0 = self.position_regressor(q)
        theta = (
            self.theta
            if theta is None
            else _as_vector("theta", theta, self.num_parameters)
        )
        return W @ theta + x0

    def position_regressor(self, q) -> tuple[np.ndarray, np.ndarray]:
        """(W, x0) with p_0E = W(q) theta + x0(q); W is 3 x h."""
        q = self._check_q(q)
        W, x0, _, _ = self._kernel(q, q, False)
        return W, x0

    def evaluate(self, q, qdot, velocity: bool):
        """(W, x0, R, v0) without input checks (the simulation blocks' fast path).

        q and qdot must be float64 arrays of shape (N,); with velocity False, R
        and v0 are zeros and qdot is not read.
        """
        return self._kernel(q, qdot, velocity)

    def _kernel(self, q, qdot, velocity: bool):
        unknown, known, lengths = self._index_arrays
        return _dh_kernel(
            self.alpha,
            self.theta_offset,
            lengths,
            self.tool,
            unknown,
            known,
            q,
            qdot,
            velocity,
        )

    @cached_property
    def _index_arrays(self):
        unknown = np.array(self.unknown, dtype=np.int64)
        known_mask = np.ones(2 * self.num_joints, bool)
        known_mask[list(self.unknown)] = False
        known = np.flatnonzero(known_mask).astype(np.int64)
        return unknown, known, np.ascontiguousarray(self.lengths)

    def regressors(self, q, qdot):
        """(W, x0, R, v0) in one pass: p_0E = W theta + x0, pdot_0E = R theta + v0."""
        q = self._check_q(q)
        qdot = self._check_q(qdot, "qdot")
        return self._kernel(q, qdot, True)

    def velocity_regressor(self, q, qdot) -> np.ndarray:
        """R(q, qdot) (3 x h) with pdot_0E = J(q, theta) qdot = R theta (eq. 3).

        This is dW/dt. It assumes the known lengths and the tool offset are zero
        or that their velocity contribution is accounted for separately; see
        :meth:`velocity_offset`.
        """
        Rf, _ = self._velocity_regressor_full(q, qdot)
        return Rf

    def velocity_offset(self, q, qdot) -> np.ndarray:
        """d x0/dt: the end-effector velocity due to the known lengths and tool."""
        _, v0 = self._velocity_regressor_full(q, qdot)
        return v0

    def _velocity_regressor_full(self, q, qdot):
        q = self._check_q(q)
        qdot = self._check_q(qdot, "qdot")
        _, _, R, v0 = self._kernel(q, qdot, True)
        return R, v0

    def jacobian(self, q, theta=None) -> np.ndarray:
        """Translational Jacobian J(q, theta) (3 x N) of p_0E, in DH frame 0."""
        q = self._check_q(q)
        n = self.num_joints
        J = np.empty((3, n))
        for j in range(n):
            e = np.zeros(n)
            e[j] = 1.0
            J[:, j] = self.velocity_regressor(q, e) @ (
                self.theta if theta is None else theta
            ) + self.velocity_offset(q, e)
        return J


# ------------------------------------------------------------------ URDF chains
_REVOLUTE = 0
_PRISMATIC = 1


@njit(cache=True)
def _frame_chain_kernel(types, axes, R_fixed, columns, q, qdot, velocity):
    """One pass over a joint-frame chain: W (3 x h), x0 (3,), R (3 x h), v0 (3,).

    Block k (3 columns) of the full regressor is R_{0,k}, the orientation of the
    frame in which translation t_k is expressed (k = 0: the base frame, so the
    identity; k = i >= 1: M_i, the child frame of joint i). The time derivative of
    R_{0,k} e_c is w_k x (R_{0,k} e_c), with w_k the angular velocity of M_k in 0.
    Prismatic joints add the known R_{0,F_i} a_i q_i to x0 (and its derivative
    w_{i-1} x (R_{0,F_i} a_i q_i) + R_{0,F_i} a_i qdot_i to v0).
    """
    n = types.shape[0]
    WL = np.zeros((3, 3 * (n + 1)))
    RL = np.zeros((3, 3 * (n + 1)))
    x0 = np.zeros(3)
    v0 = np.zeros(3)
    R = np.eye(3)
    w = np.zeros(3)
    for r in range(3):
        WL[r, r] = 1.0
    F = np.empty((3, 3))
    for i in range(n):
        # R_{0,F_i} = R_{0,M_{i-1}} R_{M_{i-1},F_i} (R_{0,F_1} = R_{0,F_1} fixed).
        for r in range(3):
            for c in range(3):
                F[r, c] = (
                    R[r, 0] * R_fixed[i, 0, c]
                    + R[r, 1] * R_fixed[i, 1, c]
                    + R[r, 2] * R_fixed[i, 2, c]
                )
        # The joint axis in 0 (the same in F_i and M_i).
        ax0 = F[0, 0] * axes[i, 0] + F[0, 1] * axes[i, 1] + F[0, 2] * axes[i, 2]
        ax1 = F[1, 0] * axes[i, 0] + F[1, 1] * axes[i, 1] + F[1, 2] * axes[i, 2]
        ax2 = F[2, 0] * axes[i, 0] + F[2, 1] * axes[i, 1] + F[2, 2] * axes[i, 2]
        if types[i] == _REVOLUTE:
            # R_{0,M_i} = R(ax0, q_i) R_{0,F_i} (Rodrigues in frame 0).
            c = math.cos(q[i])
            s = math.sin(q[i])
            t = 1.0 - c
            K = np.empty((3, 3))
            K[0, 0] = c + t * ax0 * ax0
            K[0, 1] = t * ax0 * ax1 - s * ax2
            K[0, 2] = t * ax0 * ax2 + s * ax1
            K[1, 0] = t * ax1 * ax0 + s * ax2
            K[1, 1] = c + t * ax1 * ax1
            K[1, 2] = t * ax1 * ax2 - s * ax0
            K[2, 0] = t * ax2 * ax0 - s * ax1
            K[2, 1] = t * ax2 * ax1 + s * ax0
            K[2, 2] = c + t * ax2 * ax2
            for r in range(3):
                for cc in range(3):
                    R[r, cc] = (
                        K[r, 0] * F[0, cc] + K[r, 1] * F[1, cc] + K[r, 2] * F[2, cc]
                    )
            if velocity:
                w[0] += qdot[i] * ax0
                w[1] += qdot[i] * ax1
                w[2] += qdot[i] * ax2
        else:
            p0 = ax0 * q[i]
            p1 = ax1 * q[i]
            p2 = ax2 * q[i]
            x0[0] += p0
            x0[1] += p1
            x0[2] += p2
            if velocity:
                # F_i turns with w_{i-1} (w is not yet updated: prismatic).
                v0[0] += w[1] * p2 - w[2] * p1 + ax0 * qdot[i]
                v0[1] += w[2] * p0 - w[0] * p2 + ax1 * qdot[i]
                v0[2] += w[0] * p1 - w[1] * p0 + ax2 * qdot[i]
            for r in range(3):
                for cc in range(3):
                    R[r, cc] = F[r, cc]
        # Block i + 1: t_{i+1} (= p_{M_i F_{i+1}}, or the tool p_{M_N E}) in M_i.
        for cc in range(3):
            k = 3 * (i + 1) + cc
            for r in range(3):
                WL[r, k] = R[r, cc]
            if velocity:
                RL[0, k] = w[1] * R[2, cc] - w[2] * R[1, cc]
                RL[1, k] = w[2] * R[0, cc] - w[0] * R[2, cc]
                RL[2, k] = w[0] * R[1, cc] - w[1] * R[0, cc]
    h = columns.shape[0]
    W = np.empty((3, h))
    Rv = np.empty((3, h))
    for j in range(h):
        for r in range(3):
            W[r, j] = WL[r, columns[j]]
            Rv[r, j] = RL[r, columns[j]]
    return W, x0, Rv, v0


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
                types[i], axis = _REVOLUTE, joint.revolute_axis()
            elif isinstance(joint, PrismaticJoint):
                types[i], axis = _PRISMATIC, joint.translation_axis()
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
        span = np.where(types == _REVOLUTE, np.pi, 1.0)
        lower = np.where(np.isfinite(lower), lower, -span)
        upper = np.where(np.isfinite(upper), upper, span)
        rng = np.random.default_rng(seed)
        all_columns = np.arange(3 * (n + 1), dtype=np.int64)
        zeros = np.zeros(n)
        stacked = np.concatenate(
            [
                _frame_chain_kernel(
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
        return _as_vector(name, q, self.num_joints)

    def evaluate(self, q, qdot, velocity: bool):
        """(W, x0, R, v0) without input checks (see DHChain.evaluate)."""
        return _frame_chain_kernel(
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
            else _as_vector("theta", theta, self.num_parameters)
        )
        return W @ theta + x0

    def jacobian(self, q, theta=None) -> np.ndarray:
        """Translational Jacobian (3 x N) of p_0E w.r.t. q, in frame 0."""
        q = self._check_q(q)
        theta = (
            self._theta
            if theta is None
            else _as_vector("theta", theta, self.num_parameters)
        )
        n = self.num_joints
        J = np.empty((3, n))
        for j in range(n):
            e = np.zeros(n)
            e[j] = 1.0
            _, _, R, v0 = self.evaluate(q, e, True)
            J[:, j] = R @ theta + v0
        return J


def batch_least_squares(W, y) -> np.ndarray:
    """Offline least squares theta = argmin sum_k ||y_k - W_k theta||^2.

    The statistical floor of the online kinematic estimators on the same data:
    for the position form, W_k = W(q_k) and y_k = x_k - x0(q_k) (the
    ``batch_ls_final_abs_error`` of a run is |theta_LS - theta|). Solved by a QR
    factorization of the stacked regressor (lstsq), not the normal equations.

    Args:
        W: regressors (K, m, h) (or the stacked (K m, h)).
        y: measurements (K, m) (or (K m,)).

    Returns:
        theta_LS (h,).
    """
    W = np.asarray(W, dtype=float)
    y = np.asarray(y, dtype=float)
    if W.ndim == 3:
        W = W.reshape(-1, W.shape[-1])
    if W.ndim != 2 or y.size != W.shape[0]:
        raise ValueError(
            f"W must be (K, m, h) or (K m, h) and y (K, m) to match; got W "
            f"{np.shape(W)} and y {y.shape}"
        )
    y = y.reshape(-1)
    finite = np.isfinite(W).all(axis=1) & np.isfinite(y)
    if not finite.any():
        raise ValueError("no finite sample in W and y")
    theta, _, rank, _ = np.linalg.lstsq(W[finite], y[finite], rcond=None)
    if rank < W.shape[1]:
        raise ValueError(
            f"the data do not excite every parameter: rank {rank} < {W.shape[1]}"
        )
    return theta


def batch_ls_final_abs_error(chain, Q, X) -> np.ndarray:
    """|theta_LS - theta| (h,), m: the kinematic runs' ``batch_ls_final_abs_error``.

    theta_LS is :func:`batch_least_squares` on every logged sample of the run
    (the joint positions Q (K, N) the regressor saw and the measured
    end-effector positions X (K, 3) the estimator saw, noise included): the
    statistical floor of any estimator fed the same measurements.

    To log exactly the samples a discrete estimator reads, log its inputs
    through a ``ZeroOrderHold(time_step, size)`` (row k + 1 of that log is what
    the update at t_k read): a logger on the ports themselves shows a discrete
    MultibodyPlant's state one step later than the discrete blocks read it, and
    a RandomSource's noise not (measured with drake 1.51), so q and the noisy x
    would be mispaired. benchmarks/kinematic_position_noise.py does this.
    """
    W, y = position_measurements(chain, Q, X)
    return np.abs(batch_least_squares(W, y) - chain.theta)


def velocity_unidentifiable(
    chain, num_samples: int = 100, seed: int = 0, rtol: float = 1e-8
) -> tuple[str, ...]:
    """Names of the parameters that no velocity measurement can identify.

    The filtered (velocity) form of law (12) sees theta only through
    pdot_0E = R(q, qdot) theta + v0 = d/dt (W(q) theta + x0), i.e. through the
    differences W(q) theta - W(q') theta. Its unidentifiable directions are the
    null space of the stacked W(q_k) - W(q_0) over random q_k (uniform in
    [-pi, pi]): on a JointFrameChain the translations that no joint moves (the
    base translation and, along the first joint's axis, the sum of the first
    offsets). A parameter is named when that null space has a component on it
    larger than ``rtol`` (relative to the largest singular value, as for the
    rank). Baxter's DH lengths: none.

    Args:
        chain: a DHChain or a JointFrameChain.
        num_samples: random joint positions stacked.
        seed: of those samples.
        rtol: singular values below rtol times the largest count as zero.
    """
    rng = np.random.default_rng(seed)
    Q = rng.uniform(-np.pi, np.pi, (num_samples + 1, chain.num_joints))
    W0 = chain.position_regressor(Q[0])[0]
    D = np.vstack([chain.position_regressor(q)[0] - W0 for q in Q[1:]])
    _, sv, Vt = np.linalg.svd(D)
    sv = np.concatenate([sv, np.zeros(Vt.shape[0] - sv.size)])
    null = Vt[sv <= rtol * sv[0]]
    if null.size == 0:
        return ()
    weight = np.linalg.norm(null, axis=0)
    names = chain.parameter_names
    return tuple(names[k] for k in np.flatnonzero(weight > math.sqrt(rtol)))


def position_measurements(chain, Q, X) -> tuple[np.ndarray, np.ndarray]:
    """Stacks W(q_k) (K, 3, h) and y_k = x_k - x0(q_k) (K, 3) of a logged run.

    Args:
        chain: a DHChain or a JointFrameChain.
        Q: joint positions (K, N), rad or m.
        X: measured end-effector positions (K, 3), m, in the chain's frame 0.
    """
    Q = np.asarray(Q, dtype=float)
    X = np.asarray(X, dtype=float)
    if Q.ndim != 2 or Q.shape[1] != chain.num_joints or X.shape != (Q.shape[0], 3):
        raise ValueError(
            f"Q must be (K, {chain.num_joints}) and X (K, 3); got {Q.shape}, {X.shape}"
        )
    K = Q.shape[0]
    W = np.empty((K, 3, chain.num_parameters))
    y = np.empty((K, 3))
    for k in range(K):
        W[k], x0 = chain.position_regressor(np.ascontiguousarray(Q[k]))
        y[k] = X[k] - x0
    return W, y


def _baxter_dh() -> DHChain:
    """Table II of the paper, with the lengths measured from models/ (the truth).

    Row i of Table II maps to the URDF joints as follows (the DH frames sit at the
    URDF joint frames, shifted along the joint axes):
      a1 = x of left_s1's origin, a3 = x of left_e1's, a5 = x of left_w1's;
      d3 = x of left_e0 + z of left_e1; d5 = x of left_w0 + z of left_w1;
      d7 = x of left_w2 + z of the left_hand weld.
    """
    o = models.baxter_joint_origins()
    a1 = o["left_s1"][0]
    a3 = o["left_e1"][0]
    a5 = o["left_w1"][0]
    d3 = o["left_e0"][0] + o["left_e1"][2]
    d5 = o["left_w0"][0] + o["left_w1"][2]
    d7 = o["left_w2"][0] + o["left_hand"][2]
    half_pi = np.pi / 2
    return DHChain(
        alpha=np.array([0.0, -half_pi, half_pi, -half_pi, half_pi, -half_pi, half_pi]),
        a=np.array([0.0, a1, 0.0, a3, 0.0, a5, 0.0]),
        d=np.array([0.0, 0.0, d3, 0.0, d5, 0.0, d7]),
        theta_offset=np.array([0.0, half_pi, 0.0, 0.0, 0.0, 0.0, 0.0]),
        # theta = [a1, a3, a5, d3, d5, d7]
        unknown=(1, 3, 5, 7 + 2, 7 + 4, 7 + 6),
    )


#: The paper's Table II for the Baxter left arm; theta = [a1, a3, a5, d3, d5, d7].
BAXTER_DH: DHChain = _baxter_dh()

#: The paper's nominal values of [a1, a3, a5, d3, d5, d7] (Section V-A), in metres.
PAPER_TABLE_II_THETA = np.array([0.069, 0.069, 0.01, 0.36435, 0.37429, 0.22953])
