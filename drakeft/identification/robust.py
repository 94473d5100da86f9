"""The two refinements of the batch fit: the identification part's gaps filled
(``fill_gaps``) and Huber's loss on the measured torque (``huber_fit``).

Layer: identification.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from drakeft.identification.batch import fit_linear
from drakeft.identification.smoothing import GAP_STEPS, parallel_filter
from drakeft.logs import JointLog

__all__ = ["GAP_ITERATIONS", "HUBER_C", "HUBER_ITERATIONS", "fill_gaps", "huber_fit"]

#: Huber's tuning constant (95 % efficiency under Gaussian noise) and the
#: pseudo-observation iterations of the robust fit.
HUBER_C = 1.345


HUBER_ITERATIONS = 6


#: Iterations of the gap filling (fill_gaps).
GAP_ITERATIONS = 2


def fill_gaps(model, ident: JointLog, rows, full: bool):
    """(log, rows, number of samples filled): the identification part with its
    gaps (more than smoothing.GAP_STEPS median steps without a sample, e.g.
    dropped bursts) filled at the grid's stamps, then filtered again. In a gap
    q and v are the filtered grid's (Hermite segments across the gap) and tau
    the current batch fit's prediction there (refitted GAP_ITERATIONS times):
    a gap then adds no residual, and the filter no longer spreads a straight
    line of tau across it into the rows around it."""
    t = ident.t
    h = rows.time_step
    gaps = np.flatnonzero(np.diff(t) > GAP_STEPS * h)
    if gaps.size == 0:
        return ident, rows, 0
    tg = rows.grid[0]
    inside = np.zeros(tg.size, dtype=bool)
    for g in gaps:
        inside |= (tg > t[g] + 0.5 * h) & (tg < t[g + 1] - 0.5 * h)
    idx = np.flatnonzero(inside)
    q, v, a = (x[idx] for x in rows.grid[1:4])
    Yg = model.base_regressor_batch(q, v, a)
    order = np.argsort(np.concatenate([t, tg[idx]]), kind="stable")
    filled = ident
    for _ in range(GAP_ITERATIONS):
        fit = fit_linear(model, rows.Yr, rows.tau)
        tau = Yg @ fit.values

        def merged(x, y):
            return np.concatenate([x, y])[order]

        filled = dataclasses.replace(
            ident,
            t=merged(t, tg[idx]),
            q=merged(ident.q, q),
            v=merged(ident.v if ident.v is not None else rows.at(t)[1], v),
            tau=merged(ident.tau, tau),
            x=None,
        )
        rows = parallel_filter(
            filled, rows.cutoff_hz, rows.stride, model=model, full=full
        )
    return filled, rows, int(idx.size)


def huber_fit(model, ident, rows, Yr, fit, lags: int):
    """The batch fit with Huber's loss on the measured torque, by iteratively
    reweighted least squares in its pseudo-observation form (Huber, Robust
    Statistics, 1981, sec. 7.8): the residual r of the measured torque about
    the fit's prediction (at the log's stamps) is clipped to +-c s (c =
    HUBER_C, s = 1.4826 MAD of r per joint), tau* = prediction + clipped r is
    filtered like tau, and the fit repeated. A torque spike then weighs as a
    c s residual, before the filter spreads it. Returns (fit, filtered tau*
    at the rows, the FilteredRows of tau* or None)."""
    clipped = 0.0
    filtered = rows
    for _ in range(HUBER_ITERATIONS):
        if rows is None:
            pred = Yr @ fit.values
        else:
            pred_rows = rows.Yr_states @ fit.values
            pred = np.column_stack(
                [np.interp(ident.t, rows.t, pred_rows[:, j]) for j in
                 range(pred_rows.shape[1])]
            )  # fmt: skip
        r = ident.tau - pred
        s = 1.4826 * np.median(np.abs(r - np.median(r, axis=0)), axis=0)
        c = HUBER_C * np.maximum(s, 1e-12)
        clipped = float(np.mean(np.abs(r) > c))
        tau_star = pred + np.clip(r, -c, c)
        if rows is None:
            tau_fit = tau_star
        else:
            filtered = parallel_filter(
                ident, rows.cutoff_hz, rows.stride, tau=tau_star, model=model
            )
            tau_fit = filtered.tau
        fit = fit_linear(model, Yr, tau_fit, correlation_lags=lags)
    fit.extra["robust"] = {
        "loss": "huber",
        "c": HUBER_C,
        "iterations": HUBER_ITERATIONS,
        "clipped_fraction": clipped,
    }
    return fit, tau_fit, filtered
