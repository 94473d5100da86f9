"""DHChain: modified-DH (Craig) kinematics, linear in the DH lengths (eqs. 1-3).

Layer: numerics. The compiled pass is drakeft.kernels.dh.dh_kernel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from drakeft.kernels.dh import dh_kernel
from drakeft.kinematics.arrays import as_vector

__all__ = ["DHChain"]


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
            object.__setattr__(self, name, as_vector(name, value, n))
            getattr(self, name).setflags(write=False)
        object.__setattr__(self, "tool", as_vector("tool", self.tool, 3))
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
        return as_vector(name, q, self.num_joints)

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
            else as_vector("theta", theta, self.num_parameters)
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
        return dh_kernel(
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
