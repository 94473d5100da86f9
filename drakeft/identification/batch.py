"""Batch least squares on the base parameters (offline, from a whole log).

Layer: numerics. Steps:

1. Smoothing: by default (drakeft.identification.pipeline) the parallel
   filtering of drakeft.identification.smoothing (the same zero-phase low-pass
   on tau and on the regressor's columns, then decimation); ``fit_batch`` and
   ``identify(half_width=...)`` keep the older zero-phase local cubic smoother
   on the actual (irregular) stamps (model.local_polynomial): q and v smoothed,
   a the derivative of the smoothed v, the measured tau used as it is.
2. Y_r = the base regressor (rigid body + friction + armature) at (q, v, a).
3. OLS: theta_r = argmin sum_k ||Y_r,k theta - tau_k||^2; then, with weighting,
   WLS with each joint's rows scaled by 1 / sigma_j, sigma_j the RMS of its OLS
   residual (joints with small torques are not drowned by the shoulder).
4. Standard deviations from the residual covariance:
   cov(theta_r) = (sum_k Y_r,k^T Sigma^-1 Y_r,k)^-1, Sigma = diag(sigma_j^2)
   (for filtered rows, whose residuals are correlated, the Newey-West sandwich:
   fit_linear's correlation_lags).

Before solving, the excitation is checked: the columns of Y_r are scaled by their
size over random states (BaseParameters' sampling), and a scaled singular value
below ``min_singular_ratio`` times the largest means too little excitation.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from drakeft.identification.model import (
    IdentificationModel,
    default_half_width,
    smoothed_states,
)
from drakeft.kernels.linalg import (
    jacobi_scaled_cholesky_solve,
    joint_normal_equations,
    weighted_normal_equations,
)

__all__ = [
    "ExcitationError",
    "LinearFit",
    "check_excitation",
    "fit_batch",
    "fit_linear",
]

#: Smallest scaled singular value (relative to the largest) of an exciting log.
MIN_SINGULAR_RATIO = 1e-5


class ExcitationError(ValueError):
    """Too little excitation: the message gives the rank and the parameters that
    cannot be identified from the log."""


@dataclasses.dataclass
class LinearFit:
    """Base-parameter estimate of one method.

    Attributes:
        names: the base parameter names (model.base.names).
        values: theta_r.
        std: their standard deviations (NaN where not computed).
        residual_rms: (N,) RMS of the fit residual per joint on the fitted part (N m).
        extra: method-specific numbers (solver status, forgetting, ...).
    """

    names: tuple[str, ...]
    values: np.ndarray
    std: np.ndarray
    residual_rms: np.ndarray
    extra: dict = dataclasses.field(default_factory=dict)


def check_excitation(
    model: IdentificationModel, Yr: np.ndarray, min_ratio: float = MIN_SINGULAR_RATIO
) -> dict:
    """Raises ExcitationError if the stacked base regressor Yr (rows x P_r) is
    numerically rank deficient; returns {"rank", "condition"} otherwise."""
    return _check_gram(model, Yr.T @ Yr, Yr.shape[0], min_ratio)


def _check_gram(model, G, rows, min_ratio=MIN_SINGULAR_RATIO) -> dict:
    scale = model.column_scale * np.sqrt(rows)
    Gs = G / scale[:, None] / scale[None, :]
    lam, vec = np.linalg.eigh(0.5 * (Gs + Gs.T))
    sv = np.sqrt(np.clip(lam, 0.0, None))[::-1]
    vec = vec[:, ::-1]
    weak = sv < min_ratio * sv[0]
    rank = int(np.sum(~weak))
    if rank < sv.size:
        names = model.base.names
        null = np.abs(vec[:, weak])
        bad = sorted({int(np.argmax(null[:, j])) for j in range(null.shape[1])})
        bad += [
            int(i) for i in np.flatnonzero(null.max(axis=1) > 0.3) if int(i) not in bad
        ]
        listed = ", ".join(names[i] for i in bad[:12])
        more = f" and {len(bad) - 12} more" if len(bad) > 12 else ""
        raise ExcitationError(
            f"too little excitation to identify the base parameters: rank {rank} of "
            f"{sv.size}; unidentifiable from this log: {listed}{more}"
        )
    return {"rank": rank, "condition": float(sv[0] / sv[-1])}


def fit_batch(
    model: IdentificationModel,
    log,
    *,
    half_width: float | None = None,
    weighted: bool = True,
) -> LinearFit:
    """OLS or WLS (see the module docstring) on a JointLog whose columns are in
    the model's joint order. half_width (s) is that of the zero-phase smoother
    (None: model.default_half_width)."""
    if half_width is None:
        half_width = default_half_width(log.t)
    q, v, a = smoothed_states(log, half_width)
    fit = fit_linear(model, model.base_regressor_batch(q, v, a), log.tau, weighted)
    fit.extra["half_width_s"] = half_width
    return fit


def fit_linear(
    model: IdentificationModel,
    Yr: np.ndarray,
    tau: np.ndarray,
    weighted: bool = True,
    correlation_lags: int = 0,
) -> LinearFit:
    """OLS, then WLS if ``weighted``, of tau_k = Yr_k theta_r over K samples.

    Solved from the per-joint normal equations G_j = sum_k Yr_kj^T Yr_kj,
    b_j = sum_k Yr_kj^T tau_kj (Jacobi-scaled Cholesky; the scaled condition is
    checked by check_excitation first).

    Args:
        Yr: (K, N, P_r) base regressor at the smoothed states.
        tau: (K, N) measured torques (N m).
        correlation_lags: 0 for white residuals; L > 0 for rows whose
            residuals are correlated over about L rows (filtered, decimated
            rows): the covariance is then the Newey-West (Bartlett-weighted)
            sandwich A^-1 S A^-1 over lags -L..L, so the std stay honest.

    Raises:
        ExcitationError: Yr is numerically rank deficient (check_excitation).
    """
    K, n, p = Yr.shape
    G, b = joint_normal_equations(Yr, tau)
    info = _check_gram(model, G.sum(axis=0), K * n)
    sigma = np.ones(n)
    theta = _solve(G, b, sigma)
    res = tau - Yr @ theta
    rms = np.sqrt(np.mean(res * res, axis=0))
    if weighted:
        sigma = np.maximum(rms, 1e-9 * max(rms.max(), 1e-300))
        theta = _solve(G, b, sigma)
        res = tau - Yr @ theta
        rms = np.sqrt(np.mean(res * res, axis=0))
    # cov = (sum_j G_j / sigma_j^2)^-1 with sigma_j from the final residuals
    w = 1.0 / np.maximum(rms, 1e-300) ** 2
    A_inv = np.linalg.inv(np.tensordot(w, G, axes=1))
    if correlation_lags > 0:
        U = np.einsum("kjp,kj->kp", Yr, res * w)  # per-row scores
        S = U.T @ U
        for lag in range(1, min(int(correlation_lags), K - 1) + 1):
            C = U[lag:].T @ U[:-lag]
            S += (1.0 - lag / (correlation_lags + 1.0)) * (C + C.T)
        cov = A_inv @ S @ A_inv
    else:
        cov = A_inv
    cov = cov * (K * n / max(K * n - p, 1))
    std = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    info.update(weighted=weighted, samples=K, correlation_lags=int(correlation_lags))
    return LinearFit(model.base.names, theta, std, rms, info)


def _solve(G: np.ndarray, b: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """argmin sum_k ||diag(1/sigma) (Yr_k theta - tau_k)||^2 from the per-joint
    normal equations (G_j, b_j), Jacobi-scaled."""
    A, r = weighted_normal_equations(G, b, 1.0 / sigma**2)
    return jacobi_scaled_cholesky_solve(A, r)
