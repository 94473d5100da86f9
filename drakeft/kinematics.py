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

Layer: numerics. Imports only drakeft.models (for the Baxter values).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numba import njit

from drakeft import models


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
