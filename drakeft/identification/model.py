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
import functools
import math
from pathlib import Path

import numpy as np

from drakeft.dynamics import BaseParameters, DynamicRegressor, JointModel
from drakeft.kernels.smoothing import local_polynomial_kernel
from drakeft.online.natural import pseudo_inertia
from drakeft.robots import RobotModel, load_robot

__all__ = [
    "COULOMB_VELOCITY",
    "IdentificationModel",
    "default_half_width",
    "local_polynomial",
    "pseudo_inertia",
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

    @functools.cached_property
    def column_scale(self) -> np.ndarray:
        """The RMS of each base-regressor column over 200 sampled states (seed 2),
        (P_r,): the Jacobi scale of drakeft.identification.batch's rank check.
        Computed on first use, then kept."""
        Q, V, A = self.regressor.sample_states(200, seed=2)
        Y = self.base_regressor_batch(Q, V, A).reshape(-1, self.base.num_base)
        return np.sqrt(np.mean(Y * Y, axis=0))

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


# ---- signals -----------------------------------------------------------------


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
    local_polynomial_kernel(t, Y, float(half_width), int(degree), out)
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
