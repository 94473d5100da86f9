"""Stick-slip friction the fit can represent: a Stribeck term next to the
model's smoothed Coulomb friction, its velocity chosen from the data.

Layer: identification (numpy).

Real joints stick: near v = 0 the friction rises above the Coulomb level
(static friction) and decays to it within a Stribeck velocity v_s. The
model's fc tanh(v / v_c) cannot represent that, and the excess is not noise:
on the synthetic stick-slip logs (+50 % of fc, v_s = 0.05 rad/s) it is
1.3 sigma of torque RMS, and least squares on the *exact* regressor is 9-13 %
off in the base parameters (benchmarks/bench_identify_floor.py). Per joint j,

    tau_j += fs_j tanh(v_j / v_c) exp(-(v_j / v_s)^2)

with one v_s for the arm and fs_j linear. ``choose_stribeck`` fits the base
parameters and fs jointly (weighted least squares on the parallel-filtered
rows, the Stribeck columns through the same filter) for each v_s of
``STRIBECK_VELOCITIES`` (a log grid, rad/s), refines the best by a
golden-section search in log v_s between its neighbours (a v_s off by 13 %
left 2.2 % instead of 1.7 % on an 8-s Baxter log), and keeps the v_s of least
residual if it lowers the residual RMS by more than ``STRIBECK_GAIN`` (10 %)
relative to the fit without the term; else no term. (N extra parameters on
thousands of rows lower it by ~0.05 % by chance alone; on the synthetic logs
without stick-slip the narrowest v_s still lowers it by 1.5-2.2 %, absorbing
a small mismatch near v = 0 with nonsense fs up to 0.5 N m, and the
stick-slip logs' drop is 69-70 %.) The identification
then runs on the torque with the Stribeck torque removed (``corrected``),
and every prediction adds it back (the held-out scores compare like with
like). The term is recorded in identification.json (``smoothing.stribeck``) and,
when adopted, in identified_robot.yaml (the RobotConfig field ``stribeck``,
which ``drakeft run`` puts in the plant); identified.urdf holds no friction
but the viscous (Drake's URDF has no Coulomb or Stribeck term).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from drakeft.kernels.linalg import (
    jacobi_scaled_ridge_solve,
    joint_normal_equations,
    weighted_normal_equations,
)

__all__ = [
    "STRIBECK_GAIN",
    "STRIBECK_VELOCITIES",
    "choose_stribeck",
    "corrected",
    "stribeck_columns",
    "stribeck_torque",
]

#: Stribeck velocities v_s (rad/s) tried: 0.01 * sqrt(2)^k, k = 0..8.
STRIBECK_VELOCITIES = tuple(round(0.01 * math.sqrt(2.0) ** k, 4) for k in range(9))

#: Golden-section steps that refine v_s between the best grid point's neighbours.
STRIBECK_REFINE = 8

#: The least relative drop of the residual RMS that adopts the term.
STRIBECK_GAIN = 0.1


def stribeck_columns(v: np.ndarray, v_s: float, v_c: float) -> np.ndarray:
    """(K, N) tanh(v / v_c) exp(-(v / v_s)^2) per joint (N m per N m of fs)."""
    v = np.asarray(v, dtype=float)
    return np.tanh(v / v_c) * np.exp(-((v / v_s) ** 2))


def stribeck_torque(entry: dict | None, v: np.ndarray, v_c: float) -> np.ndarray:
    """(K, N) the Stribeck torque of a ``choose_stribeck`` entry at v (zeros
    without a term)."""
    if not entry or entry.get("velocity_rad_s") is None:
        return np.zeros_like(np.asarray(v, dtype=float))
    fs = np.asarray(entry["excess_coulomb_nm"], dtype=float)
    return stribeck_columns(v, entry["velocity_rad_s"], v_c) * fs


def _wls(Yr: np.ndarray, tau: np.ndarray, S: np.ndarray | None, grams=None):
    """(theta, residual RMS per joint) of WLS (OLS, then weights 1 / rms_j^2)
    of tau = Yr theta + S fs (S: (K, N), one fs per joint, or None). ``grams``:
    joint_normal_equations(Yr, tau), shared by the calls; fs_j enters joint
    j's rows only, so the augmented normal equations are bordered blocks."""
    G, b = joint_normal_equations(Yr, tau) if grams is None else grams
    n, p = b.shape
    if S is not None:
        c = np.einsum("kjp,kj->jp", Yr, S)  # Yr_j^T s_j
        d = np.einsum("kj,kj->j", S, S)
        e = np.einsum("kj,kj->j", S, tau)
    w = np.ones(n)
    for _ in range(2):
        A, r = weighted_normal_equations(G, b, w)
        if S is not None:
            A2 = np.zeros((p + n, p + n))
            A2[:p, :p] = A
            A2[:p, p:] = (w[:, None] * c).T
            A2[p:, :p] = w[:, None] * c
            A2[p:, p:] = np.diag(w * d)
            A, r = A2, np.concatenate([r, w * e])
        theta = jacobi_scaled_ridge_solve(A, r, 1e-12)
        res = tau - Yr @ theta[:p]
        if S is not None:
            res = res - S * theta[p:]
        rms = np.sqrt(np.mean(res * res, axis=0))
        w = 1.0 / np.maximum(rms, 1e-12 * max(rms.max(), 1e-300)) ** 2
    return theta, rms


def choose_stribeck(model, rows) -> dict:
    """The Stribeck entry of identification.json from parallel-filtered rows
    (smoothing.FilteredRows with Yr): {"velocity_rad_s" (None: no term),
    "excess_coulomb_nm", "chosen_by", "curve": {"velocity_rad_s",
    "residual_rms"}, "residual_rms_without"} (residual RMS over joints of the
    weighted fit, N m, relative to the joint's own RMS weighting)."""
    n = model.num_joints
    v_c = model.coulomb_velocity
    Yr = rows.Yr
    grams = (np.einsum("kjp,kjq->jpq", Yr, Yr), np.einsum("kjp,kj->jp", Yr, rows.tau))
    _, rms0 = _wls(rows.Yr, rows.tau, None, grams)
    score0 = float(np.sqrt(np.mean(rms0 * rms0)))

    def score(v_s):
        S = rows.filter_decimated(lambda q, v, a: stribeck_columns(v, v_s, v_c))
        theta, rms = _wls(rows.Yr, rows.tau, S, grams)
        return float(np.sqrt(np.mean(rms * rms))), theta[-n:]

    grid = STRIBECK_VELOCITIES
    scores = [score(v_s)[0] for v_s in grid]
    k = int(np.argmin(scores))
    # golden-section search of log v_s between the best point's neighbours
    lo = math.log(grid[max(k - 1, 0)])
    hi = math.log(grid[min(k + 1, len(grid) - 1)])
    g = 0.5 * (math.sqrt(5.0) - 1.0)
    x1, x2 = hi - g * (hi - lo), lo + g * (hi - lo)
    f1, f2 = score(math.exp(x1))[0], score(math.exp(x2))[0]
    for _ in range(STRIBECK_REFINE):
        if f1 < f2:
            hi, x2, f2 = x2, x1, f1
            x1 = hi - g * (hi - lo)
            f1 = score(math.exp(x1))[0]
        else:
            lo, x1, f1 = x1, x2, f2
            x2 = lo + g * (hi - lo)
            f2 = score(math.exp(x2))[0]
    v_best = float(f"{math.exp(x1 if f1 < f2 else x2):.4g}")
    best, fs = score(v_best)
    if best > scores[k]:
        v_best, (best, fs) = grid[k], score(grid[k])
    adopted = best < (1.0 - STRIBECK_GAIN) * score0
    return {
        "model": "fs tanh(v / v_c) exp(-(v / v_s)^2) per joint",
        "velocity_rad_s": v_best if adopted else None,
        "excess_coulomb_nm": fs.tolist() if adopted else None,
        "residual_rms": best,
        "chosen_by": (
            f"least filtered-row residual over the grid, refined by "
            f"{STRIBECK_REFINE + 2} golden-section steps between the best "
            f"point's neighbours; adopted if it lowers the residual RMS by > "
            f"{100 * STRIBECK_GAIN:g} %"
        ),
        "curve": {"velocity_rad_s": list(STRIBECK_VELOCITIES), "residual_rms": scores},
        "residual_rms_without": score0,
    }


def corrected(log, entry: dict | None, v: np.ndarray, v_c: float):
    """``log`` with the Stribeck torque at the (smoothed) velocities v of its
    stamps removed from tau (the log itself without a term)."""
    if not entry or entry.get("velocity_rad_s") is None:
        return log
    tau = log.tau - stribeck_torque(entry, v, v_c)
    return dataclasses.replace(log, tau=tau, x=None)
