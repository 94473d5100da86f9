"""The identification model: a robot's rigid-body regressor plus joint friction and
armature columns, its base parameters, and the smoothing of logged signals.

Layer: numerics (MultibodyPlant only for the model; no systems).

Model of the measured joint torque (N m), per joint j, at each sample:

    tau = S(q, v, a) Phi  +  fv * v  +  fc * tanh(v / v_c)  +  Ia * a
        = Y(q, v, a) theta,        theta = [Phi; fv; fc; Ia]

with S the Newton-Euler regressor of drakeft.dynamics (eq. 6; Phi per link
[m, m c, I about the body origin in the body frame]), fv the viscous friction
(N m s/rad), fc the Coulomb friction (N m) smoothed over v_c (rad/s) and Ia the
armature (reflected rotor inertia, kg m^2): drakeft.dynamics.DynamicRegressor
with a JointModel(viscous, coulomb, armature). theta has 10 N + 3 N entries; its
base parameters (the identifiable combinations, eqs. 13-16) come from
drakeft.dynamics.BaseParameters over random states (armature Ia_1 of a joint whose
axis is vertical, for example, combines with Izz of link 1).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
from numba import njit

from drakeft.dynamics import BaseParameters, DynamicRegressor, JointModel
from drakeft.robots import RobotModel, load_robot

__all__ = [
    "COULOMB_VELOCITY",
    "IdentificationModel",
    "default_half_width",
    "local_polynomial",
    "resolve_robot",
    "smoothed_states",
]

#: v_c of tanh(v / v_c), the smoothed Coulomb friction (rad/s).
COULOMB_VELOCITY = 0.01

#: Keys of IdentificationModel.split for the joint terms of drakeft.dynamics.JointModel.
TERM_KEYS = {"fv": "viscous", "fc": "coulomb", "fo": "offset", "ia": "armature"}


# ---- robots ------------------------------------------------------------------


def resolve_robot(spec) -> RobotModel:
    """The drakeft.robots.RobotModel of a name, a RobotConfig YAML or URDF file, a
    mapping or a RobotConfig (drakeft.robots.load_robot, cached); a RobotModel
    is returned as it is.

    Raises:
        ValueError (drakeft.robots.RobotError): unknown name, missing file, ...
    """
    if isinstance(spec, RobotModel):
        return spec
    return load_robot(spec)


def load_like(robot: RobotModel, urdf: str | Path, **overrides) -> RobotModel:
    """The RobotModel of another URDF of the same arm (e.g. identified.urdf),
    mounted and locked as ``robot``; ``overrides`` replace RobotConfig fields
    (e.g. joint_damping="keep")."""
    config = dataclasses.replace(
        robot.config,
        urdf=str(Path(urdf).resolve()),
        name=f"{robot.name}:{urdf}",
        **overrides,
    )
    return load_robot(config)


# ---- the model ---------------------------------------------------------------


class IdentificationModel:
    """Regressor Y(q, v, a) of [Phi; fv; fc; ia] for one robot, its base
    parameters and its nominal (URDF) values. See the module docstring.

    Args:
        robot: a drakeft.robots.RobotModel, or anything load_robot accepts
            (a name such as "baxter" or "panda", a RobotConfig YAML, a URDF).
        friction: include the viscous and Coulomb columns (default True).
        armature: include the armature columns (default True).
        offset: include a constant torque offset per joint (sensor bias or
            asymmetric friction; default False).
        coulomb_velocity: v_c (rad/s), > 0.
    """

    def __init__(
        self,
        robot,
        friction: bool = True,
        armature: bool = True,
        coulomb_velocity: float = COULOMB_VELOCITY,
        offset: bool = False,
    ):
        if not (math.isfinite(coulomb_velocity) and coulomb_velocity > 0):
            raise ValueError(f"coulomb_velocity must be > 0, got {coulomb_velocity}")
        self.robot = resolve_robot(robot)
        self.name = self.robot.name
        self.plant = self.robot.plant
        self.regressor = self.robot.regressor
        self.friction = bool(friction)
        self.armature = bool(armature)
        self.offset = bool(offset)
        self.coulomb_velocity = float(coulomb_velocity)
        n = self.regressor.num_joints
        self.num_joints = n
        self.joint_names = self.regressor.joint_names
        #: The regressor with joint terms (drakeft.dynamics.DynamicRegressor).
        self.dynamic = DynamicRegressor(
            self.regressor,
            JointModel(
                viscous=self.friction,
                coulomb=self.friction,
                armature=self.armature,
                offset=self.offset,
                coulomb_velocity=self.coulomb_velocity,
            ),
        )
        self.parameter_names = self.dynamic.parameter_names
        self.num_parameters = self.dynamic.num_parameters
        self.num_rigid = 10 * n
        Q, V, A = self.regressor.sample_states(200, seed=1)
        W = self.regressor_batch(Q, V, A).reshape(-1, self.num_parameters)
        self.base = BaseParameters(W, self.parameter_names)
        self.theta_nominal = self._nominal()
        self.children_nominal = self._children()

    # ---- parameters --------------------------------------------------------

    def _nominal(self) -> np.ndarray:
        """theta of the URDF: its inertias, joint damping as fv, fc = 0, and the
        actuators' reflected rotor inertia as ia (drakeft.robots keeps the URDF
        values on the RobotModel and removes them from its plant)."""
        context = self.plant.CreateDefaultContext()
        n = self.num_joints
        ia = np.asarray(self.robot.reflected_inertia, dtype=float)
        values = {
            "viscous": np.asarray(self.robot.joint_damping, dtype=float),
            "coulomb": np.zeros(n),
            "offset": np.zeros(n),
            "armature": ia if ia.size == n else np.zeros(n),
        }
        parts = [self.regressor.parameters(context)]
        parts += [values[t] for t in self.dynamic.joint_model.terms]
        return np.concatenate(parts)

    def _children(self) -> np.ndarray:
        """(N, 10): per link, the nominal parameters of the bodies welded to it (not
        the link's own), about its origin in its frame."""
        plant = self.plant
        context = plant.CreateDefaultContext()
        out = np.zeros((self.num_joints, 10))
        for i, group in enumerate(self.regressor.lumped_body_names):
            B = plant.GetBodyByName(group[0])
            for name in group[1:]:
                body = plant.GetBodyByName(name)
                X_Bb = plant.CalcRelativeTransform(
                    context, B.body_frame(), body.body_frame()
                )
                M = (
                    body.CalcSpatialInertiaInBodyFrame(context)
                    .ReExpress(X_Bb.rotation())
                    .Shift(-X_Bb.translation())
                )
                out[i] += spatial_inertia_to_phi(M)
        return out

    def rigid(self, theta) -> np.ndarray:
        """The Phi (10 N) part of theta."""
        return np.asarray(theta)[..., : self.num_rigid]

    def split(self, theta) -> dict[str, np.ndarray]:
        """theta as {"phi": (N, 10), "fv", "fc", "fo", "ia": (N,)} (viscous,
        Coulomb, offset, armature; zeros for a term not modeled)."""
        theta = np.asarray(theta, dtype=float)
        n = self.num_joints
        out = {"phi": theta[: 10 * n].reshape(n, 10)}
        terms = self.dynamic.joint_model.terms
        for key, term in TERM_KEYS.items():
            out[key] = (
                theta[self.dynamic.term_indices(term)] if term in terms else np.zeros(n)
            )
        return out

    def term_indices(self, term: str) -> np.ndarray:
        """Indices in theta of a joint term ("viscous", "coulomb", "offset",
        "armature"); empty if not modeled."""
        if term not in self.dynamic.joint_model.terms:
            return np.zeros(0, dtype=int)
        return self.dynamic.term_indices(term)

    # ---- regressors --------------------------------------------------------

    def regressor_batch(self, Q, V, A) -> np.ndarray:
        """Y(q, v, a) over K samples: (K, N) arrays in, (K, N, P) out (P = all
        standard parameters, rigid first; DynamicRegressor.regressor_batch)."""
        return self.dynamic.regressor_batch(Q, V, A)

    def base_regressor_batch(self, Q, V, A) -> np.ndarray:
        """(K, N, num_base): Y reduced to the base parameters."""
        return self.base.reduce(self.regressor_batch(Q, V, A))

    def torque(self, theta, Q, V, A) -> np.ndarray:
        """(K, N) predicted torques Y(q, v, a) theta (N m)."""
        return self.regressor_batch(Q, V, A) @ np.asarray(theta, dtype=float)


def spatial_inertia_to_phi(M) -> np.ndarray:
    """[m, m c, I_o (xx xy xz yy yz zz)] of a Drake SpatialInertia about its point."""
    m = M.get_mass()
    h = m * np.asarray(M.get_com())
    I_o = M.CalcRotationalInertia().CopyToFullMatrix3()
    return np.array(
        [m, *h, I_o[0, 0], I_o[0, 1], I_o[0, 2], I_o[1, 1], I_o[1, 2], I_o[2, 2]]
    )


def pseudo_inertia(phi) -> np.ndarray:
    """The 4x4 pseudo-inertia J = [[tr(I)/2 1 - I, h], [h^T, m]] of one link's
    [m, h, I_o]; phi is physically consistent iff J is positive semidefinite
    (Wensing, Kim, Slotine 2017)."""
    phi = np.asarray(phi, dtype=float)
    m, h = phi[0], phi[1:4]
    I = _inertia_matrix(phi[4:10])
    J = np.empty((4, 4))
    J[:3, :3] = 0.5 * np.trace(I) * np.eye(3) - I
    J[:3, 3] = h
    J[3, :3] = h
    J[3, 3] = m
    return J


def _inertia_matrix(i6) -> np.ndarray:
    xx, xy, xz, yy, yz, zz = i6
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


# ---- signals -----------------------------------------------------------------


@njit(cache=True)
def _cholesky_solve_inplace(G, R):  # pragma: no cover
    """R <- G^-1 R for a small symmetric positive definite G (G is overwritten
    with its Cholesky factor in the lower triangle)."""
    m = G.shape[0]
    for j in range(m):
        s = G[j, j]
        for k in range(j):
            s -= G[j, k] * G[j, k]
        d = np.sqrt(s)
        G[j, j] = d
        for i in range(j + 1, m):
            s = G[i, j]
            for k in range(j):
                s -= G[i, k] * G[j, k]
            G[i, j] = s / d
    for c in range(R.shape[1]):
        for i in range(m):
            s = R[i, c]
            for k in range(i):
                s -= G[i, k] * R[k, c]
            R[i, c] = s / G[i, i]
        for i in range(m - 1, -1, -1):
            s = R[i, c]
            for k in range(i + 1, m):
                s -= G[k, i] * R[k, c]
            R[i, c] = s / G[i, i]


@njit(cache=True)
def _local_polynomial(t, Y, half_width, degree, out):  # pragma: no cover
    """out[d, k, :] = d-th derivative (d = 0, 1, 2) at t[k] of the least-squares
    polynomial of ``degree`` through the samples within +-half_width of t[k]."""
    K, n = Y.shape
    m = degree + 1
    G = np.empty((m, m))
    R = np.empty((m, n))
    pw = np.empty(2 * m)
    lo = 0
    hi = 0
    for k in range(K):
        while t[k] - t[lo] > half_width:
            lo += 1
        while hi + 1 < K and t[hi + 1] - t[k] <= half_width:
            hi += 1
        a, b = lo, hi
        while b - a + 1 < m + 2:  # too few samples (ends, gaps): widen
            if a > 0:
                a -= 1
            if b - a + 1 < m + 2 and b + 1 < K:
                b += 1
            if a == 0 and b == K - 1:
                break
        G[:, :] = 0.0
        R[:, :] = 0.0
        s = half_width
        for j in range(a, b + 1):
            x = (t[j] - t[k]) / s
            p = 1.0
            for e in range(2 * m):
                pw[e] = p
                p *= x
            for r in range(m):
                for c in range(m):
                    G[r, c] += pw[r + c]
                for c in range(n):
                    R[r, c] += pw[r] * Y[j, c]
        _cholesky_solve_inplace(G, R)
        coef = R
        for c in range(n):
            out[0, k, c] = coef[0, c]
            out[1, k, c] = coef[1, c] / s if m > 1 else 0.0
            out[2, k, c] = 2.0 * coef[2, c] / (s * s) if m > 2 else 0.0


def local_polynomial(t, Y, half_width: float, degree: int = 3) -> np.ndarray:
    """Zero-phase local polynomial smoothing on irregular stamps (a Savitzky-Golay
    filter that uses the actual sample times).

    Returns (3, K, n): the smoothed value, first and second derivative at every
    t[k], from the least-squares polynomial of ``degree`` through the samples
    within +-half_width (s) of t[k]. For a signal of frequency f the relative
    error of the first derivative of a cubic fit is of order (2 pi f w)^4.
    """
    t = np.ascontiguousarray(t, dtype=float)
    Y = np.ascontiguousarray(Y, dtype=float)
    if Y.ndim == 1:
        Y = Y[:, None]
    if not (math.isfinite(half_width) and half_width > 0):
        raise ValueError(f"half_width must be > 0 s, got {half_width}")
    if not (1 <= int(degree) <= 5):
        raise ValueError(f"degree must be in 1..5, got {degree}")
    if Y.shape[0] != t.size or t.size < int(degree) + 3:
        raise ValueError(f"need >= {degree + 3} samples of shape ({t.size}, n)")
    out = np.empty((3, Y.shape[0], Y.shape[1]))
    _local_polynomial(t, Y, float(half_width), int(degree), out)
    return out


def default_half_width(t) -> float:
    """The smoother's default half-width (s) for stamps t: 40 ms at a median step
    of 1 ms, scaled by the cube root of the median step (the variance of the
    smoothed derivative goes as step / width^3), within [20, 100] ms."""
    step = float(np.median(np.diff(np.asarray(t, dtype=float))))
    return float(np.clip(0.04 * np.cbrt(step / 1e-3), 0.02, 0.1))


def smoothed_states(log, half_width: float | None = None):
    """(q, v, a), each (K, N), of a JointLog by zero-phase local cubic smoothing:
    q and v smoothed, a the derivative of the smoothed v (or, without a logged v,
    v and a the first two derivatives of a local quartic through q).
    half_width None: default_half_width(log.t)."""
    if half_width is None:
        half_width = default_half_width(log.t)
    q = local_polynomial(log.t, log.q, half_width, 3)[0]
    if log.v is not None:
        fit = local_polynomial(log.t, log.v, half_width, 3)
        return q, fit[0], fit[1]
    fit = local_polynomial(log.t, log.q, 1.5 * half_width, 4)
    return q, fit[1], fit[2]
