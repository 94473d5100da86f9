"""Metrics of a dynamic run, computed only from its logs (tracking, parameters,
chattering, saturation) and the regressor's per-call time.

Layer: builders (numpy only).
"""

from __future__ import annotations

import time

import numpy as np

from drakeft.dynamics import InertialRegressor

__all__ = [
    "compute_metrics",
    "regressor_call_time",
    "rejected_counts",
    "settling_time",
]


def settling_time(t, rel, threshold):
    """First log time after which rel stays <= threshold; None if never."""
    above = np.flatnonzero(~(rel <= threshold))
    if above.size == 0:
        return float(t[0])
    if above[-1] == len(rel) - 1:
        return None
    return float(t[above[-1] + 1])


def compute_metrics(
    result, effort, tracking_start: float = 5.0, duration: float | None = None
) -> dict:
    """Tracking, parameter, chattering and saturation metrics of a run.

    - tracking_rmse: per joint sqrt(mean (q - q_d)^2) over t >= tracking_start (rad);
      tracking_rmse_overall: the same over all joints.
    - final_param_error: |Phi_hat_r - Phi_r| per base parameter at the end (None
      for PID); final_rel_error ||.||/||Phi_r||; num_outside_tolerance: entries
      outside max(1% |Phi_r|, 1e-4).
    - time_to_rel_error_5pct / 1pct: first time after which ||Phi_hat_r - Phi_r||
      / ||Phi_r|| stays below 5% / 1% (None if it does not).
    - torque_tv_per_s: sum over steps and joints of |tau_k+1 - tau_k|, divided by
      the duration (N m/s), of the commanded torque.
    - saturation_clips: control steps where a joint's command exceeded its effort
      limit (per joint and total).

    ``duration``: simulated time of the run (s) if it stopped early, else the
    config's.
    """
    t, cfg = result.t, result.config
    span = cfg.duration if duration is None else duration
    mask = t >= tracking_start - 1e-9
    err = result.q - result.q_d
    rmse = (
        np.sqrt(np.mean(err[mask] ** 2, axis=0))
        if mask.any()
        else np.full(err.shape[1], np.nan)
    )
    m = dict(
        tracking_rmse=rmse.tolist(),
        tracking_rmse_overall=float(np.sqrt(np.mean(err[mask] ** 2)))
        if mask.any()
        else None,
        max_abs_tracking_error=np.abs(err[mask]).max(axis=0).tolist()
        if mask.any()
        else None,
    )
    phi_r = result.phi_r
    norm_r = float(np.linalg.norm(phi_r))
    if result.phi_hat is not None:
        final = np.abs(result.phi_hat[-1] - phi_r)
        rel = np.linalg.norm(result.phi_hat - phi_r, axis=1) / norm_r
        tol = np.maximum(0.01 * np.abs(phi_r), 1e-4)
        m.update(
            final_param_error=final.tolist(),
            final_rel_error=float(rel[-1]),
            num_outside_tolerance=int(np.sum(final > tol)),
            time_to_rel_error_5pct=settling_time(t, rel, 0.05),
            time_to_rel_error_1pct=settling_time(t, rel, 0.01),
        )
    else:
        m.update(
            final_param_error=None,
            final_rel_error=None,
            num_outside_tolerance=None,
            time_to_rel_error_5pct=None,
            time_to_rel_error_1pct=None,
        )
    if result.qb is not None:
        m["final_qb_rel_error"] = float(np.linalg.norm(result.qb[-1] - phi_r) / norm_r)
    tau = result.tau
    m["torque_tv_per_s"] = float(np.abs(np.diff(tau, axis=0)).sum() / span)
    m["torque_tv_per_s_per_joint"] = (
        np.abs(np.diff(tau, axis=0)).sum(axis=0) / span
    ).tolist()
    clips = (np.abs(tau) > effort[None, :]).sum(axis=0)
    m["saturation_clips"] = int(clips.sum())
    m["saturation_clips_per_joint"] = clips.astype(int).tolist()
    m["saturation_enabled"] = bool(cfg.saturate)
    m["max_abs_torque"] = np.abs(tau).max(axis=0).tolist()
    return m


def regressor_call_time(regressor: InertialRegressor, q, v, num: int = 200) -> float:
    """Time (s) of one call of the compiled regressor inside a kernel: the median
    over 5 rounds of the per-sample time of ``regressor_batch`` on ``num`` rows of
    the (K, N) arrays q, v (vdot = 0), without Python's per-call overhead."""
    k = min(num, len(q))
    Q = np.ascontiguousarray(q[:k])
    V = np.ascontiguousarray(v[:k])
    rounds = []
    for _ in range(5):
        t0 = time.perf_counter()
        regressor.regressor_batch(Q, V, np.zeros_like(V))
        rounds.append((time.perf_counter() - t0) / k)
    return float(np.median(rounds))


def rejected_counts(diagram, context) -> dict:
    """{system name: samples it rejected} of every subsystem of ``diagram`` with
    a ``rejected_count`` output (FilteredRegressor, VelocityEstimator,
    DelayedVelocityEstimator, ...), read from the root ``context``. A block
    that rejects a sample holds (or, for the momentum filter, only decays) its
    state and counts it, so a non-zero count says what was left out."""
    counts = {}
    for system in diagram.GetSystems():
        getter = getattr(system, "get_output_port_rejected_count", None)
        if getter is None:
            continue
        value = getter().Eval(system.GetMyContextFromRoot(context))
        counts[system.get_name()] = int(value[0])
    return counts
