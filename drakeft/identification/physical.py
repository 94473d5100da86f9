"""Physically consistent identification: every link a real mass distribution.

Layer: numerics (pydrake.solvers only). The decision variables are all standard
parameters theta = [Phi_1..Phi_N; fv; fc; ia] (not only the base set), and

    minimize    (1/K) sum_k ||Sigma^-1/2 (Y(q_k, v_k, a_k) theta - tau_k)||^2
                + lambda ||D^-1 (theta - theta_nominal)||^2
    subject to  J(Phi_i - Phi_i,welded) >= eps_i I    (4x4 pseudo-inertia, PSD)
                fv >= 0, fc >= 0, Ia >= 0 (an offset term is free)

with Y, the smoothed (q, v, a) and Sigma = diag(sigma_j^2) as in the batch fit,
J(phi) = [[tr(I)/2 1 - I, h], [h^T, m]] (Wensing, Kim and Slotine, "Linear Matrix
Inequalities for Physically Consistent Inertial Parameter Identification", RA-L
2017). J >= 0 is equivalent to the link's parameters being those of some
non-negative mass density; eps_i > 0 keeps the mass and the principal moments of
the link's own body (what identified.urdf writes: Phi_i minus the bodies the URDF
welds to it, which keep their URDF values) strictly positive. D scales each
parameter by its link's nominal mass and a 0.1-m length; lambda is
``regularization`` times the mean diagonal of the scaled data term, small
enough that the data decide every identifiable direction, and the nominal URDF
the others. It is a semidefinite program with a convex quadratic cost, solved by
Clarabel (or SCS), which ship with the drake wheel.
"""

from __future__ import annotations

import numpy as np
from pydrake.solvers import (
    ClarabelSolver,
    MathematicalProgram,
    ScsSolver,
    SolverOptions,
)

from drakeft.identification.batch import LinearFit
from drakeft.identification.model import IdentificationModel
from drakeft.online.natural import pseudo_inertia

__all__ = ["SolverError", "fit_physical", "is_physically_consistent"]

#: Length scale of the parameter scaling D (m).
LENGTH_SCALE = 0.1


class SolverError(ValueError):
    """The SDP solver failed; the message gives its status."""


def _pseudo_inertia_basis() -> np.ndarray:
    """(10, 4, 4): J(e_j), so that J(phi) = sum_j phi_j J(e_j)."""
    return np.array([pseudo_inertia(e) for e in np.eye(10)])


def fit_physical(
    model: IdentificationModel,
    Y: np.ndarray,
    tau: np.ndarray,
    sigma: np.ndarray,
    *,
    regularization: float = 1e-10,
    margin: float = 1e-6,
    solver: str = "clarabel",
    solver_options: dict | None = None,
) -> tuple[np.ndarray, LinearFit]:
    """Solves the SDP of the module docstring.

    Args:
        Y: (K, N, P) standard regressor Y(q, v, a) at the smoothed states.
        tau: (K, N) measured torques (N m).
        sigma: (N,) per-joint noise scale (N m) of the weighting.
        regularization: lambda relative to the mean scaled data curvature.
        margin: eps_i = margin * m_i r^2, relative to each link's nominal scale.
        solver: "clarabel" or "scs".
        solver_options: options passed to that solver (e.g. {"max_iter": 50}).

    Returns:
        (theta, fit): all standard parameters, and their base projection as a
        LinearFit (std from the residual covariance, as the batch fit's).

    Raises:
        SolverError: with the solver's status, if it does not succeed or the
            solution is not physically consistent.
    """
    K, n, p = Y.shape
    sigma = np.asarray(sigma, dtype=float)
    Yw = (Y / sigma[None, :, None]).reshape(-1, p)
    tw = (tau / sigma[None, :]).reshape(-1)
    H = Yw.T @ Yw / K
    g = Yw.T @ tw / K
    theta0 = model.theta_nominal
    children = model.children_nominal
    # D: per link mass scale m_s and length r
    d = np.ones(p)
    mass_scale = np.maximum(theta0[: 10 * n : 10], 0.1)
    r = LENGTH_SCALE
    for i in range(n):
        ms = mass_scale[i]
        d[10 * i] = ms
        d[10 * i + 1 : 10 * i + 4] = ms * r
        d[10 * i + 4 : 10 * i + 10] = ms * r * r
    d[model.term_indices("armature")] = 0.01  # kg m^2 (friction: N m s/rad, N m)
    Hx = d[:, None] * H * d[None, :]
    gx = d * g
    x0 = theta0 / d
    lam = float(regularization) * float(np.mean(np.diag(Hx)))
    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(p, "x")
    # cost x^T Hx x - 2 gx^T x + lam |x - x0|^2 (constant dropped)
    Q = 2.0 * (Hx + lam * np.eye(p))
    b = -2.0 * (gx + lam * x0)
    prog.AddQuadraticCost(0.5 * (Q + Q.T), b, x, is_convex=True)
    basis = _pseudo_inertia_basis()
    for i in range(n):
        eps = float(margin) * mass_scale[i] * r * r
        F0 = -pseudo_inertia(children[i]) - eps * np.eye(4)
        F = [F0] + [d[10 * i + j] * basis[j] for j in range(10)]
        prog.AddLinearMatrixInequalityConstraint(F, x[10 * i : 10 * i + 10])
    passive = np.concatenate(
        [model.term_indices(t) for t in ("viscous", "coulomb", "armature")]
    ).astype(int)
    if passive.size:  # the offset, if modeled, has either sign
        prog.AddBoundingBoxConstraint(0.0, np.inf, x[passive])
    solver_obj = ClarabelSolver() if solver == "clarabel" else ScsSolver()
    if not solver_obj.available():
        raise SolverError(f"{solver} is not available in this drake build")
    options = SolverOptions()
    for key, value in (solver_options or {}).items():
        options.SetOption(solver_obj.solver_id(), key, value)
    result = solver_obj.Solve(prog, None, options)
    status = result.get_solution_result()
    if not result.is_success():
        raise SolverError(
            f"physical fit: {solver} failed with status {status.name} (no URDF written)"
        )
    theta = d * result.GetSolution(x)
    ok, worst = is_physically_consistent(model, theta)
    if not ok:
        raise SolverError(
            f"physical fit: {solver} returned {status.name} but link inertias are "
            f"not physically consistent (smallest pseudo-inertia eigenvalue "
            f"{worst:.3g}); no URDF written"
        )
    res = tau - Y @ theta
    rms = np.sqrt(np.mean(res * res, axis=0))
    base = model.base
    Yr = base.reduce(Y)
    Yrw = (Yr / np.maximum(rms, 1e-300)[None, :, None]).reshape(-1, base.num_base)
    cov = np.linalg.inv(Yrw.T @ Yrw)
    fit = LinearFit(
        base.names,
        base.project(theta),
        np.sqrt(np.clip(np.diag(cov), 0.0, None)),
        rms,
        {
            "solver": solver,
            "status": status.name,
            "regularization": lam,
            "min_pseudo_inertia_eigenvalue": worst,
        },
    )
    return theta, fit


def is_physically_consistent(
    model: IdentificationModel, theta, tol: float = 0.0
) -> tuple[bool, float]:
    """(every link's own pseudo-inertia has eigenvalues > tol and its mass > 0,
    the smallest eigenvalue). The link's own part is Phi_i minus its welded
    bodies' URDF values (those stay as the URDF has them)."""
    phi = np.asarray(theta, dtype=float)[: 10 * model.num_joints].reshape(-1, 10)
    own = phi - model.children_nominal
    worst = min(float(np.linalg.eigvalsh(pseudo_inertia(o))[0]) for o in own)
    return bool(worst > tol and np.all(own[:, 0] > 0)), worst
