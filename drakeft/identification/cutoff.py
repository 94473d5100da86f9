"""The low-pass cut-off of parallel filtering, chosen from the data by blocked
cross-validation (drakeft.identification.smoothing filters; this module chooses).

The cut-off is chosen by blocked cross-validation on the identification part
only (:func:`choose_cutoff`): its decimated rows are cut into ``CV_CHUNKS``
consecutive chunks; each of the ``CV_FOLDS`` folds holds out a run of chunks,
drops one chunk on each side of it (so that the filter cannot carry the
held-out torque into the training rows), fits the base parameters by weighted
least squares on the filtered torque of the other rows, and scores the
prediction on the held-out rows against the *measured* (unfiltered) torque. The
score of a cut-off is the RMSE over all folds and joints; the grid is
``CUTOFF_GRID_HZ`` below 0.4 times the log's Nyquist frequency. A low cut-off
removes real dynamics from q, v, a (the prediction misses them); a high one
lets the noise of a (and of tau) into the fit: the curve has a minimum.

Layer: identification (numpy).
"""

from __future__ import annotations

import numpy as np

from drakeft.identification.smoothing import (
    FilteredRows,
    grid_step,
    nyquist_hz,
    parallel_filter,
)
from drakeft.kernels.linalg import (
    jacobi_scaled_ridge_solve,
    joint_normal_equations,
    weighted_normal_equations,
)

__all__ = [
    "CUTOFF_GRID_HZ",
    "CV_CHUNKS",
    "CV_FOLDS",
    "SCORE_STEP",
    "choose_cutoff",
    "cutoff_grid",
    "cv_score",
]

#: Cut-offs (Hz) the cross-validation tries (those below 0.4 x Nyquist).
CUTOFF_GRID_HZ = (1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 7.0, 10.0, 14.0, 20.0, 28.0, 40.0)

#: The cross-validation scores every cut-off at the log's stamps this far apart (s).
SCORE_STEP = 0.01

#: Chunks and folds of the blocked cross-validation.
CV_CHUNKS = 20
CV_FOLDS = 5


def _grams(Yr: np.ndarray, y: np.ndarray, chunks: np.ndarray, count: int):
    """Per chunk and joint: G[c, j] = sum Yr^T Yr, b[c, j] = sum Yr^T y."""
    _, n, p = Yr.shape
    G = np.zeros((count, n, p, p))
    b = np.zeros((count, n, p))
    for c in range(count):
        rows = chunks == c
        G[c], b[c] = joint_normal_equations(Yr[rows], y[rows])
    return G, b


def _solve(G: np.ndarray, b: np.ndarray, w: np.ndarray) -> np.ndarray:
    """argmin sum_j w_j ||Y_j theta - y_j||^2 from per-joint normal equations,
    Jacobi-scaled, with a tiny ridge (cross-validation folds may lack the
    excitation of some direction; their score then shows it)."""
    A, r = weighted_normal_equations(G, b, w)
    return jacobi_scaled_ridge_solve(A, r, 1e-10)


def cv_score(model, rows: FilteredRows, score_t: np.ndarray) -> float:
    """The blocked cross-validation RMSE (N m) of one cut-off's rows (see the
    module docstring): WLS on the filtered torque and regressor, scored at the
    stamps ``score_t`` (the same for every cut-off) against the measured torque
    with the unfiltered regressor at the filtered states."""
    Yr = rows.Yr
    t0, t1 = rows.grid[0][0], rows.grid[0][-1]
    count = CV_CHUNKS

    def chunk_of(t):
        return np.minimum(((t - t0) / (t1 - t0) * count).astype(int), count - 1)

    chunks = chunk_of(rows.t)
    G, b = _grams(Yr, rows.tau, chunks, count)
    Gt, bt = G.sum(axis=0), b.sum(axis=0)
    theta = _solve(Gt, bt, np.ones(Yr.shape[1]))
    res = rows.tau - Yr @ theta
    w = 1.0 / np.maximum(np.mean(res * res, axis=0), 1e-300)
    q, v, a, _ = rows.at(score_t)
    Ys = model.base_regressor_batch(q, v, a)
    tau_s = rows.tau_at(score_t)
    score_chunks = chunk_of(score_t)
    sq = np.zeros(Yr.shape[1])
    used = 0
    bounds = np.linspace(0, count, CV_FOLDS + 1).round().astype(int)
    for f in range(CV_FOLDS):
        lo, hi = bounds[f], bounds[f + 1]
        drop = list(range(max(lo - 1, 0), min(hi + 1, count)))
        Gf = Gt - G[drop].sum(axis=0)
        bf = bt - b[drop].sum(axis=0)
        theta_f = _solve(Gf, bf, w)
        test = (score_chunks >= lo) & (score_chunks < hi)
        e = tau_s[test] - Ys[test] @ theta_f
        sq += (e * e).sum(axis=0)
        used += int(test.sum())
    return float(np.sqrt(np.mean(sq / max(used, 1))))


def cutoff_grid(t) -> list[float]:
    """The cut-offs of CUTOFF_GRID_HZ that the stamps t allow (< 0.4 Nyquist)."""
    nyq = nyquist_hz(t)
    return [f for f in CUTOFF_GRID_HZ if f < 0.4 * nyq]


def choose_cutoff(model, log, grid=None) -> tuple[float, dict]:
    """(the cut-off of least blocked-CV RMSE, the curve {"cutoff_hz",
    "cv_torque_rmse"}) on ``log`` (the identification part only). Every cut-off
    uses the decimation of the highest one, so all are scored on the same rows.

    (Measured, not adopted: the curve is flat near its minimum while the base
    error keeps falling with the cut-off on the clean and burst logs (Baxter
    clean 0.70 / 0.44 % at 10 / 14 Hz), but not on others (a log with torque
    offsets: 2.43 / 2.93 %; docs/identification.md): "the highest cut-off
    within 1 % of the least" did not help on every case.)"""
    grid = cutoff_grid(log.t) if grid is None else list(grid)
    if not grid:
        raise ValueError(
            f"the log's Nyquist frequency {nyquist_hz(log.t):.3g} Hz is below every "
            f"cut-off of the grid {CUTOFF_GRID_HZ}"
        )
    h = grid_step(log.t)
    score_t = log.t[:: max(1, int(round(SCORE_STEP / h)))]
    scores = [
        cv_score(model, parallel_filter(log, f, model=model), score_t) for f in grid
    ]
    best = grid[int(np.argmin(scores))]
    return best, {"cutoff_hz": list(grid), "cv_torque_rmse": scores}
