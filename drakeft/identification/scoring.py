"""The smoothing entry of ``identify`` and the scores of its predictions: the
held-out torque RMSE against the measured and the filtered torque, on the
validation part and on another whole log.

Layer: identification.
"""

from __future__ import annotations

import time

import numpy as np

from drakeft.identification.cutoff import (
    CUTOFF_GRID_HZ,
    CV_CHUNKS,
    CV_FOLDS,
    choose_cutoff,
)
from drakeft.identification.model import local_polynomial, smoothed_states
from drakeft.identification.preparation import check_cutoff
from drakeft.identification.results import MethodResult
from drakeft.identification.smoothing import (
    FILTER_ORDER,
    nyquist_hz,
    parallel_filter,
)
from drakeft.identification.stribeck import corrected
from drakeft.logs import JointLog

__all__ = [
    "LOCAL_CUBIC",
    "PARALLEL",
    "choose_smoothing",
    "filtered_validation",
    "method_result",
    "torque_rmse",
    "score_log",
    "states_at_stamps",
]

#: smoothing["method"] of the two smoothers.
PARALLEL = "butterworth zero-phase parallel filtering"


LOCAL_CUBIC = "local cubic (q, v only)"


def torque_rmse(tau: np.ndarray, predicted: np.ndarray) -> np.ndarray:
    return np.sqrt(np.mean((tau - predicted) ** 2, axis=0))


def method_result(
    fit, predicted, validation, t0: float, filtered, **extra
) -> MethodResult:
    """A method's MethodResult: its held-out torque RMSE on the validation log
    against the measured torque and, ``filtered`` = (filtered torque, filtered
    prediction), against the filtered one; its wall time since t0
    (time.perf_counter)."""
    return MethodResult(
        fit,
        torque_rmse(validation.tau, predicted),
        time.perf_counter() - t0,
        predicted,
        torque_rmse_filtered=torque_rmse(*filtered),
        **extra,
    )


def choose_smoothing(model, ident: JointLog, cutoff, half_width) -> dict:
    """The smoothing of identify (its identification.json entry): the cut-off
    checked against the Nyquist frequency, or chosen by cross-validation on
    the identification part only."""
    if half_width is not None:
        return {"method": LOCAL_CUBIC, "half_width_s": float(half_width),
                "cutoff_hz": None, "cv_curve": None}  # fmt: skip
    nyquist = nyquist_hz(ident.t)
    out = {"method": PARALLEL, "order": FILTER_ORDER, "nyquist_hz": nyquist}
    if cutoff is not None:
        check_cutoff(ident, cutoff)
        cutoff = float(cutoff)
        out.update(cutoff_hz=cutoff, chosen_by="--cutoff", cv_curve=None)
        return out
    best, curve = choose_cutoff(model, ident)
    curve.update(folds=CV_FOLDS, chunks=CV_CHUNKS, grid_hz=list(CUTOFF_GRID_HZ))
    out.update(
        cutoff_hz=best,
        chosen_by="blocked cross-validation on the identification part",
        cv_curve=curve,
    )
    return out


def filtered_validation(model, log: JointLog, smoothing: dict, full: bool):
    """(F(tau), F(Y_r), F(Y) or None) of a validation log: the torque and the
    regressor's columns through the same filter (parallel filtering), at the
    decimated rows; with the local cubic smoother, the smoothed torque and the
    regressor at the log's stamps."""
    if smoothing["method"] == LOCAL_CUBIC:
        q, v, a, tau_f = states_at_stamps(log, smoothing)
        Y = model.regressor_batch(q, v, a)
        return tau_f, model.base.reduce(Y), Y
    rows = parallel_filter(log, smoothing["cutoff_hz"], model=model, full=full)
    return rows.tau, rows.Yr, rows.Y


def states_at_stamps(log: JointLog, smoothing: dict):
    """(q, v, a, filtered tau), each (K, N), at the log's own stamps, smoothed
    as ``smoothing`` (an identification.json "smoothing" entry) says."""
    if smoothing["method"] == LOCAL_CUBIC:
        w = smoothing["half_width_s"]
        q, v, a = smoothed_states(log, w)
        return q, v, a, local_polynomial(log.t, log.tau, w, 3)[0]
    return parallel_filter(log, smoothing["cutoff_hz"]).at(log.t)


def score_log(model, log: JointLog, smoothing: dict, predictors: dict) -> dict:
    """The torque RMSE on a whole log (no split) of each predictor and of the
    nominal URDF, against the measured and the filtered torque.

    Args:
        predictors: name -> (theta, standard): standard parameters (all of
            model.parameter_names) if ``standard``, else base parameters.

    A ``smoothing["stribeck"]`` term (stribeck.py) is added to every
    predictor's torque, not to the nominal URDF's.

    Returns:
        {"source", "samples", "duration_s", "removed_rows", "issues",
        "nominal": {...}, "methods": {name: {"torque_rmse",
        "torque_rmse_overall", "filtered": {...}}}}.
    """
    q, v, a, _ = states_at_stamps(log, smoothing)
    Y = model.regressor_batch(q, v, a)
    Yr = model.base.reduce(Y)
    # a Stribeck term of the identification (stribeck.py) is part of every
    # method's prediction: they are scored on the torque without it, the
    # nominal URDF on the measured torque
    scored = corrected(log, smoothing.get("stribeck"), v, model.coulomb_velocity)
    tau_f, Yr_f, Y_f = filtered_validation(model, scored, smoothing, full=True)
    tau_raw, tau_raw_f = scored.tau, tau_f
    if scored is not log:
        tau_raw = log.tau
        tau_raw_f = filtered_validation(model, log, smoothing, full=False)[0]

    def entry(pred, pred_f, nominal=False):
        tau, tau_ff = (tau_raw, tau_raw_f) if nominal else (scored.tau, tau_f)
        rmse, rmse_f = torque_rmse(tau, pred), torque_rmse(tau_ff, pred_f)
        return {
            "torque_rmse": rmse.tolist(),
            "torque_rmse_overall": float(np.sqrt(np.mean(rmse**2))),
            "filtered": {
                "torque_rmse": rmse_f.tolist(),
                "torque_rmse_overall": float(np.sqrt(np.mean(rmse_f**2))),
            },
        }

    methods = {}
    for name, (theta, standard) in predictors.items():
        theta = np.asarray(theta, dtype=float)
        if standard:
            methods[name] = entry(Y @ theta, Y_f @ theta)
        else:
            methods[name] = entry(Yr @ theta, Yr_f @ theta)
    return {
        "source": log.source,
        "samples": log.num_samples,
        "duration_s": log.duration,
        "removed_rows": int(log.removed_rows),
        "issues": list(log.issues),
        "nominal": entry(
            Y @ model.theta_nominal, Y_f @ model.theta_nominal, nominal=True
        ),
        "methods": methods,
    }
