"""``drakeft identify LOG --robot R --payload``: a payload's 10 inertial
parameters from a joint log, with the arm's own model known (issue 23, item 3).

Layer: identification (numpy; drakeft.payload for the payload's frames and the
pseudo-inertia cone).

The arm's model is known: the rigid parameters Phi_arm (10 N) of the robot as
loaded (the URDF's, or an identified_robot.yaml's). A payload rigidly held by
the flange F adds its 10 parameters phi_p (in the last link's frame B, about
Bo) to the last link's, so, per filtered row,

    y = F(tau) - F(Y_rigid) Phi_arm = F(Y_last) phi_p + F(Y_joint) theta_joint,

Y_last the 10 regressor columns of the end link: the arm's known part is moved
to the measured side. The joint terms (viscous and Coulomb friction, armature,
an optional offset: the model's columns, as --no-friction, --no-armature and
--offset choose) are fitted next to phi_p: the URDF does not know them.
F is the parallel filtering of ``identify`` (drakeft.identification.smoothing:
the same zero-phase Butterworth low-pass on q, v, tau and the regressor's
columns, a from the filtered v), with the cut-off given or chosen by the same
blocked cross-validation.

The fit is ordinary least squares on the Jacobi-scaled columns. Its
excitation check: the condition number of the scaled regressor (largest over
smallest singular value) must be below ``MAX_CONDITION`` and its rank full,
else ExcitationError naming both (a log too short or too still).

Standard deviations: cov(x) = sigma^2 (A^T A)^-1 with A the fitted columns,
sigma^2 = RSS / (rows - p) (the least-squares covariance; the filtered rows'
residuals are correlated, so this is optimistic by about the ratio of the row
rate to the filter's band). They are propagated to the vendors' form (mass,
com = h / m in F, the inertia about the centre of mass in F) to first order:
cov(g) = J cov(phi_p) J^T, with J the Jacobian of
drakeft.payload.estimator.payload_from_parameters at the estimate, by central
differences of step 1e-6 (1 + |phi_i|) per parameter.

Physical consistency: the pseudo-inertia of the raw fit must be positive
definite; if it is not, the estimate is projected on the cone {P >= 0}
(drakeft.payload.estimator.project_to_cone, the nearest P in the Frobenius
norm) and ``payload.json`` says so (the standard deviations stay those of the
raw fit).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from drakeft.identification.batch import ExcitationError
from drakeft.identification.model import IdentificationModel
from drakeft.identification.preparation import MIN_DURATION
from drakeft.identification.scoring import choose_smoothing
from drakeft.identification.smoothing import parallel_filter
from drakeft.logs import JointLog, LogError
from drakeft.online.natural import pseudo_inertia
from drakeft.payload.estimator import payload_from_parameters, project_to_cone

__all__ = [
    "MAX_CONDITION",
    "PAYLOAD_NAMES",
    "PayloadFit",
    "fit_payload",
    "flange_pose",
    "vendor_covariance",
]

#: Largest condition number of the Jacobi-scaled payload regressor.
MAX_CONDITION = 1e4

#: phi_p's entries, in the last link's frame B, about Bo.
PAYLOAD_NAMES = ("m", "hx", "hy", "hz", "Ixx", "Ixy", "Ixz", "Iyy", "Iyz", "Izz")


@dataclasses.dataclass
class PayloadFit:
    """The payload's estimate (see the module docstring).

    Attributes:
        phi: (10,) phi_p in B (projected on the cone if the raw fit was not on it).
        phi_raw: (10,) the least-squares phi_p.
        phi_std: (10,) their standard deviations.
        joint_terms: {name: value} of the fitted joint terms.
        mass, com, inertia: the vendors' form of ``phi`` (kg, (3,) m in F,
            (3, 3) kg m^2 about the centre of mass in F).
        mass_std, com_std, inertia_std: their standard deviations.
        min_eigenvalue_raw: the smallest eigenvalue of the raw fit's
            pseudo-inertia (kg m^2).
        projected: whether the raw fit was projected on the cone.
        condition, rank, rows: of the scaled regressor; its row count.
        residual_rms: (N,) RMS of the fit's residual per joint (N m).
        smoothing: identify's "smoothing" entry (the cut-off and how chosen).
        X_BF: (R_BF (3, 3), p_BF (3,)), the flange in the last link's frame.
    """

    phi: np.ndarray
    phi_raw: np.ndarray
    phi_std: np.ndarray
    joint_terms: dict
    mass: float
    com: np.ndarray
    inertia: np.ndarray
    mass_std: float
    com_std: np.ndarray
    inertia_std: np.ndarray
    min_eigenvalue_raw: float
    projected: bool
    condition: float
    rank: int
    rows: int
    residual_rms: np.ndarray
    smoothing: dict
    X_BF: tuple

    def to_json(self, robot: str, log: JointLog) -> dict:
        """The ``payload.json`` document."""
        return {
            "robot": robot,
            "log": log.source,
            "frame": "flange (the robot's end-effector frame); inertia about the "
            "centre of mass, expressed in the flange frame",
            "mass": {"value": self.mass, "std": self.mass_std, "unit": "kg"},
            "com": {
                "value": self.com.tolist(),
                "std": self.com_std.tolist(),
                "unit": "m",
            },
            "inertia": {
                "value": self.inertia.tolist(),
                "std": self.inertia_std.tolist(),
                "unit": "kg m^2",
            },
            "physically_consistent": {
                "raw_fit_positive_definite": not self.projected,
                "min_eigenvalue_raw": self.min_eigenvalue_raw,
                "projected_onto_cone": self.projected,
                "note": "the raw fit's pseudo-inertia was not positive definite: "
                "projected onto the cone P >= 0 (nearest in the Frobenius norm); "
                "the std are the raw fit's"
                if self.projected
                else "the raw fit's pseudo-inertia is positive definite",
            },
            "parameters_last_link_frame": {
                "names": list(PAYLOAD_NAMES),
                "value": self.phi.tolist(),
                "raw": self.phi_raw.tolist(),
                "std": self.phi_std.tolist(),
            },
            "joint_terms": self.joint_terms,
            "excitation": {
                "condition": self.condition,
                "rank": self.rank,
                "max_condition": MAX_CONDITION,
                "rows": self.rows,
            },
            "residual_rms": self.residual_rms.tolist(),
            "smoothing": self.smoothing,
            "flange_in_last_link": {
                "rotation": np.asarray(self.X_BF[0]).tolist(),
                "translation": np.asarray(self.X_BF[1]).tolist(),
            },
            "std_method": "least-squares covariance sigma^2 (A^T A)^-1, "
            "sigma^2 = RSS / (rows - p), propagated to mass, com = h / m and the "
            "CoM inertia to first order (J cov J^T, J by central differences)",
        }


def flange_pose(model: IdentificationModel) -> tuple[np.ndarray, np.ndarray]:
    """(R_BF, p_BF): the robot's end-effector (flange) frame F in the last
    link's body frame B, at the default context (a weld: constant)."""
    plant = model.plant
    context = plant.CreateDefaultContext()
    B = plant.GetBodyByName(model.regressor.link_names[-1])
    F = plant.GetFrameByName(model.robot.end_effector)
    X = plant.CalcRelativeTransform(context, B.body_frame(), F)
    return X.rotation().matrix(), X.translation()


def _vendor_vector(phi, X_BF) -> np.ndarray:
    m, c, I = payload_from_parameters(phi, X_BF)
    return np.concatenate([[m], c, I.reshape(-1)])


def vendor_covariance(phi, cov, X_BF) -> np.ndarray:
    """(13, 13) first-order covariance of [mass, com (3), inertia (9, row
    major)] from phi_p's (10, 10) covariance (module docstring)."""
    phi = np.asarray(phi, dtype=float)
    J = np.empty((13, 10))
    for i in range(10):
        d = 1e-6 * (1.0 + abs(phi[i]))
        up, down = phi.copy(), phi.copy()
        up[i] += d
        down[i] -= d
        J[:, i] = (_vendor_vector(up, X_BF) - _vendor_vector(down, X_BF)) / (2 * d)
    return J @ cov @ J.T


def fit_payload(
    model: IdentificationModel, log: JointLog, cutoff: float | None = None
) -> PayloadFit:
    """The payload's parameters from ``log`` (prepared: the model's joint
    order, checked stamps; see drakeft.identification.pipeline.prepare_log).

    Raises:
        LogError: a log shorter than MIN_DURATION.
        ExcitationError: rank deficient or condition above MAX_CONDITION.
    """
    if log.duration < MIN_DURATION:
        raise LogError(
            f"{log.source or 'log'}: the log is {log.duration:.3g} s long; payload "
            f"identification needs at least {MIN_DURATION:g} s"
        )
    smoothing = choose_smoothing(model, log, cutoff, None)
    rows = parallel_filter(log, smoothing["cutoff_hz"], model=model, full=True)
    smoothing.update(time_step_s=rows.time_step, stride=rows.stride)
    n = model.num_joints
    nr = model.num_rigid
    Y = rows.Y  # (R, N, P)
    phi_arm = model.theta_nominal[:nr]
    y = (rows.tau - Y[:, :, :nr] @ phi_arm).reshape(-1)
    cols = np.concatenate(
        [np.arange(nr - 10, nr), np.arange(nr, model.num_parameters)]
    ).astype(int)
    A = Y[:, :, cols].reshape(-1, cols.size)
    p = cols.size
    scale = np.sqrt(np.mean(A * A, axis=0))
    scale[scale == 0.0] = 1.0
    As = A / scale
    U, sv, Vt = np.linalg.svd(As, full_matrices=False)
    rank = int(np.sum(sv > 1e-12 * sv[0])) if sv[0] > 0 else 0
    condition = float(sv[0] / sv[-1]) if sv[-1] > 0 else float("inf")
    if rank < p or not condition < MAX_CONDITION:
        weak = np.abs(Vt[-1])
        names = [model.parameter_names[i] for i in cols]
        worst = names[int(np.argmax(weak))]
        raise ExcitationError(
            "too little excitation to identify the payload: "
            f"the scaled regressor of its 10 parameters and the joint terms has "
            f"rank {rank} of {p} and condition number {condition:.3g} (at most "
            f"{MAX_CONDITION:g}; weakest direction mostly {worst}); use a longer "
            "log with more motion of the last joints"
        )
    xs = Vt.T @ ((U.T @ y) / sv)
    x = xs / scale
    resid = y - A @ x
    dof = max(resid.size - p, 1)
    sigma2 = float(resid @ resid) / dof
    cov_s = (Vt.T / sv**2) @ Vt
    cov = sigma2 * cov_s / np.outer(scale, scale)
    phi_raw = x[:10].copy()
    lam = float(np.linalg.eigvalsh(pseudo_inertia(phi_raw))[0])
    phi, moved = project_to_cone(phi_raw)
    projected = bool(moved or lam <= 0.0)
    X_BF = flange_pose(model)
    mass, com, inertia = payload_from_parameters(phi, X_BF)
    std = np.sqrt(
        np.clip(np.diag(vendor_covariance(phi, cov[:10, :10], X_BF)), 0, None)
    )
    terms = {
        model.parameter_names[c]: {
            "value": float(x[k]),
            "std": float(np.sqrt(cov[k, k])),
        }
        for k, c in enumerate(cols[10:], start=10)
    }
    return PayloadFit(
        phi=np.asarray(phi, dtype=float),
        phi_raw=phi_raw,
        phi_std=np.sqrt(np.diag(cov)[:10]),
        joint_terms=terms,
        mass=float(mass),
        com=np.asarray(com, dtype=float),
        inertia=np.asarray(inertia, dtype=float),
        mass_std=float(std[0]),
        com_std=std[1:4],
        inertia_std=std[4:].reshape(3, 3),
        min_eigenvalue_raw=lam,
        projected=projected,
        condition=condition,
        rank=rank,
        rows=int(rows.t.size),
        residual_rms=np.sqrt(np.mean(resid.reshape(-1, n) ** 2, axis=0)),
        smoothing=smoothing,
        X_BF=X_BF,
    )
