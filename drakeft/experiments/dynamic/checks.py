"""Design checks of a dynamic setup along its reference (reported in metrics.json):
the sampled damping ratio h lambda_max(M^-1 K), the spectral radius of the sampled
FT closed loop, and the conditioning of the stacked base regressor.

Layer: builders (numerics on the robot's plant; no diagram).
"""

from __future__ import annotations

import numpy as np
from pydrake.multibody.plant import MultibodyPlant

from drakeft.excitation import FourierExcitation
from drakeft.experiments.dynamic.config import (
    AdaptiveFiniteTime,
    DynamicExperimentConfig,
    excitation_path,
)
from drakeft.experiments.dynamic.gains import resolve_gains, robot_of
from drakeft.laws import ft_sampled_closed_loop_matrix

__all__ = ["closed_loop_spectral_radius", "damping_step_ratio", "design_checks"]


def _ft(config: DynamicExperimentConfig) -> AdaptiveFiniteTime:
    """The FT gains of the check: the configured ones, else the defaults."""
    c = config.controller
    return c if isinstance(c, AdaptiveFiniteTime) else AdaptiveFiniteTime()


def damping_step_ratio(plant: MultibodyPlant, gains, positions, time_step: float):
    """h lambda_max(M(q)^-1 diag(gains)) at each row of ``positions`` (K, N).

    For a sampled damping -K qdot with zero-order hold this is the per-step
    contraction factor's distance from 1; the explicit loop is stable only below 2.
    """
    context = plant.CreateDefaultContext()
    k_half = np.sqrt(np.asarray(gains, dtype=float))
    out = np.empty(len(positions))
    for i, q in enumerate(np.atleast_2d(positions)):
        plant.SetPositions(context, q)
        Minv = np.linalg.inv(plant.CalcMassMatrix(context))
        A = k_half[:, None] * Minv * k_half[None, :]
        out[i] = time_step * np.linalg.eigvalsh(0.5 * (A + A.T))[-1]
    return out


def closed_loop_spectral_radius(
    config: DynamicExperimentConfig,
    time_step: float | None = None,
    num: int = 100,
    discretization: str | None = None,
    inertia: str = "exact",
    inertia_floor: float | None = None,
) -> float:
    """Largest spectral radius of the sampled FT closed loop, frozen along q_d.

    At each of ``num`` samples over one period of the excitation, with M, S_r
    frozen and C neglected, the loop of one control step is
    drakeft.laws.ft_sampled_closed_loop_matrix for ``discretization``
    ("explicit": Phi_hat_k+1 first, then tau_k with it; "sample_rate_aware":
    damping and gradient through the predicted errors; default: the config's
    FT controller's), with K = K1 (+ K2/epsilon inside the boundary layer) of
    the config's robot. For "sample_rate_aware", ``inertia`` is the
    controller's M_hat without its floor: "exact" (M: a converged target or an
    exact prior) or "none" (0: the floor alone, Phi_hat = Q B_c = 0), and
    ``inertia_floor`` the controller's mu (floor mu h K1; default the
    config's). Radius > 1 means the sampled adaptive loop diverges. Parameter
    directions S_r cannot see have eigenvalue exactly 1.
    """
    h = config.time_step if time_step is None else time_step
    if inertia not in ("exact", "none"):
        raise ValueError(f"inertia must be 'exact' or 'none', got {inertia!r}")
    robot = robot_of(config)
    gains = resolve_gains(config, robot)
    ft = _ft(config)
    discretization = ft.discretization if discretization is None else discretization
    floor = ft.inertia_floor if inertia_floor is None else inertia_floor
    plant = robot.model.plant
    context = plant.CreateDefaultContext()
    excitation = FourierExcitation.load(excitation_path(config))
    K = gains.K1.copy()
    if ft.robust_term == "boundary_layer":
        K = K + gains.K2 / ft.boundary_layer
    worst = 0.0
    for t in np.linspace(0.0, excitation.period, num, endpoint=False):
        q, v, a = excitation.evaluate(t)
        plant.SetPositions(context, q)
        M = plant.CalcMassMatrix(context)
        S = robot.base.reduce(robot.regressor.slotine_li(q, v, v, a))
        A = ft_sampled_closed_loop_matrix(
            M,
            S,
            K,
            gains.adaptation_gain,
            h,
            discretization,
            inertia_model=None if inertia == "exact" else np.zeros_like(M),
            inertia_floor=floor,
            floor_damping=gains.K1,
        )
        worst = max(worst, float(np.abs(np.linalg.eigvals(A)).max()))
    return worst


def design_checks(config: DynamicExperimentConfig) -> dict:
    """Stability and excitation numbers of the configured setup along q_d."""
    robot = robot_of(config)
    gains = resolve_gains(config, robot)
    plant = robot.model.plant
    excitation = FourierExcitation.load(excitation_path(config))
    t = np.linspace(0.0, excitation.period, 400, endpoint=False)
    Q, V, A = excitation.evaluate_batch(t)
    rho = {}
    for label, h in (("control", config.time_step), ("1kHz", 1e-3)):
        r1 = damping_step_ratio(plant, gains.K1, Q, h)
        r2 = damping_step_ratio(plant, gains.K2, Q, h)
        rho[label] = dict(
            time_step=h,
            h_lambda_max_Minv_K1_max=float(r1.max()),
            h_lambda_max_Minv_K1_at_q0=float(
                damping_step_ratio(plant, gains.K1, np.zeros((1, Q.shape[1])), h)[0]
            ),
            h_lambda_max_Minv_K2_max=float(r2.max()),
            closed_loop_spectral_radius=closed_loop_spectral_radius(config, h),
        )
    S = robot.regressor.regressor_batch(Q, V, A)
    Sr = robot.base.reduce(S).reshape(-1, robot.base.num_base)
    return dict(
        stability=rho,
        cond_stacked_base_regressor=float(np.linalg.cond(Sr)),
        excitation_period=excitation.period,
        excitation_harmonics=int(excitation.a.shape[1]),
    )
