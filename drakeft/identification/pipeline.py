"""``identify``: a log and a robot in, validated models out (the CLI's engine).

The log's joint names are mapped to the robot's (drakeft.logs.map_joint_names:
a log without names in the robot's order, a common prefix or suffix, or
``joint_names``). The rows with a sample out of the robot's range are removed
and counted (drakeft.logs.remove_out_of_range: q beyond the joint range widened
by 10 % on each side, |v| above 2x the velocity limit, |tau| above 3x the effort
limit; no bound where the robot gives no limit).

The first (1 - validate_fraction) of the log's duration identifies, the rest
validates. Smoothing (drakeft.identification.smoothing): parallel filtering, the
same zero-phase Butterworth low-pass on q, v, tau and on the regressor's
columns, then decimation, with the cut-off chosen by blocked cross-validation on
the identification part only (or given). Each method predicts the held-out
torques from the held-out filtered q, v, a; the per-joint RMSE against the
measured torque (``validation``) and, filtered prediction against filtered
torque (``validation_filtered``), is reported next to the nominal URDF
model's; with ``validate_log``, on a whole other log too.
"""

from __future__ import annotations

import dataclasses
import math
import time
from pathlib import Path

import numpy as np

from drakeft.identification.batch import LinearFit, check_excitation, fit_linear
from drakeft.identification.model import (
    IdentificationModel,
    local_polynomial,
    smoothed_states,
)
from drakeft.identification.smoothing import (
    CUTOFF_GRID_HZ,
    CV_CHUNKS,
    CV_FOLDS,
    FILTER_ORDER,
    GAP_STEPS,
    ROWS_PER_CUTOFF,
    choose_cutoff,
    nyquist_hz,
    parallel_filter,
)
from drakeft.logs import (
    JointLog,
    LogError,
    check_time_unit,
    map_joint_names,
    read_log,
    remove_out_of_range,
)

__all__ = ["METHODS", "IdentificationResult", "MethodResult", "identify"]

#: Identification methods, in the order they run.
METHODS = ("batch", "physical", "online")

#: Shortest log identify accepts (s).
MIN_DURATION = 1.0


@dataclasses.dataclass
class MethodResult:
    """One method's outcome.

    Attributes:
        fit: the base-parameter estimate (names, values, std).
        torque_rmse: (N,) held-out torque RMSE per joint (N m).
        torque_rmse_overall: sqrt of the mean of the squared per-joint RMSEs (N m).
        wall_time_s: time of this method alone (s; the shared smoothing and
            regressor evaluation are in IdentificationResult.preprocessing_time_s).
        theta: all standard parameters (physical method only, else None).
        predicted: (K_val, N) held-out torque prediction (N m).
        history: online estimate over time {"t", "estimate"} (online only).
        torque_rmse_filtered: (N,) held-out RMSE against the filtered torque.
        validation_log: the score on another log (--validate-log), or None.
    """

    fit: LinearFit
    torque_rmse: np.ndarray
    wall_time_s: float
    predicted: np.ndarray
    theta: np.ndarray | None = None
    history: dict | None = None
    torque_rmse_filtered: np.ndarray | None = None
    validation_log: dict | None = None

    @property
    def torque_rmse_filtered_overall(self) -> float:
        return float(np.sqrt(np.mean(self.torque_rmse_filtered**2)))

    @property
    def torque_rmse_overall(self) -> float:
        return float(np.sqrt(np.mean(self.torque_rmse**2)))


@dataclasses.dataclass
class IdentificationResult:
    """What ``identify`` returns; ``write(out_dir)`` saves it (see the CLI)."""

    robot: str
    model: IdentificationModel
    log: JointLog
    identification_log: JointLog
    validation_log: JointLog
    methods: dict[str, MethodResult]
    nominal_rmse: np.ndarray
    nominal_predicted: np.ndarray
    excitation: dict
    preprocessing_time_s: float
    wall_time_s: float
    validate_fraction: float
    smoothing: dict = dataclasses.field(default_factory=dict)
    nominal_rmse_filtered: np.ndarray | None = None
    other_log: dict | None = None

    @property
    def nominal_rmse_overall(self) -> float:
        return float(np.sqrt(np.mean(self.nominal_rmse**2)))

    def to_json(self) -> dict:
        """The identification.json content (keys of the issue's Interface)."""
        log = self.log
        steps = log.time_steps()
        out = {
            "robot": self.robot,
            "joint_names": list(self.model.joint_names),
            "log": {
                "source": log.source,
                "samples": log.num_samples,
                "duration_s": log.duration,
                "time_step_s": {
                    "min": float(steps.min()),
                    "median": float(np.median(steps)),
                    "max": float(steps.max()),
                },
                "has_velocity": log.v is not None,
                "issues": list(log.issues),
            },
            "removed_rows": int(log.removed_rows),
            "validate_fraction": self.validate_fraction,
            "identification_samples": self.identification_log.num_samples,
            "validation_samples": self.validation_log.num_samples,
            "model": {
                "friction": self.model.friction,
                "armature": self.model.armature,
                "offset": self.model.offset,
                "coulomb_velocity_rad_s": self.model.coulomb_velocity,
                "num_standard": self.model.num_parameters,
                "num_base": self.model.base.num_base,
            },
            "excitation": self.excitation,
            "smoothing": self.smoothing,
            "nominal_validation": {
                "torque_rmse": self.nominal_rmse.tolist(),
                "torque_rmse_overall": self.nominal_rmse_overall,
            },
            "nominal_validation_filtered": {
                "torque_rmse": self.nominal_rmse_filtered.tolist(),
                "torque_rmse_overall": float(
                    np.sqrt(np.mean(self.nominal_rmse_filtered**2))
                ),
            },
            "methods": {},
            "validation_log": None
            if self.other_log is None
            else {k: v for k, v in self.other_log.items() if k != "methods"},
            "preprocessing_wall_time_s": self.preprocessing_time_s,
            "wall_time_s": self.wall_time_s,
        }
        for name, r in self.methods.items():
            entry = {
                "base_parameters": {
                    "names": list(r.fit.names),
                    "values": r.fit.values.tolist(),
                    "std": [
                        None if not np.isfinite(s) else float(s) for s in r.fit.std
                    ],
                },
                "validation": {
                    "torque_rmse": r.torque_rmse.tolist(),
                    "torque_rmse_overall": r.torque_rmse_overall,
                    "improvement_over_nominal": self.nominal_rmse_overall
                    / max(r.torque_rmse_overall, 1e-300),
                },
                "validation_filtered": {
                    "torque_rmse": r.torque_rmse_filtered.tolist(),
                    "torque_rmse_overall": r.torque_rmse_filtered_overall,
                },
                "wall_time_s": r.wall_time_s,
                "details": r.fit.extra,
            }
            if r.validation_log is not None:
                entry["validation_log"] = r.validation_log
            if r.theta is not None:
                parts = self.model.split(r.theta)
                entry["standard_parameters"] = {
                    "names": list(self.model.parameter_names),
                    "values": r.theta.tolist(),
                }
                entry["friction"] = {
                    "viscous": parts["fv"].tolist(),
                    "coulomb": parts["fc"].tolist(),
                    "armature": parts["ia"].tolist(),
                    "offset": parts["fo"].tolist(),
                }
            out["methods"][name] = entry
        return out

    def write(self, out_dir: str | Path) -> None:
        """identification.json, identified.urdf and identified_robot.yaml (if
        the physical fit ran), figures and report.md into ``out_dir`` (created
        if needed; the CLI writes through drakeft.io.atomic_output_dir). The
        files hold no absolute path: the folder can be moved."""
        from drakeft.identification.outputs import write_outputs

        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        write_outputs(self, out_dir)


#: Largest |q|, |v|, |tau| identify works with: their squares stay finite.
MAX_MAGNITUDE = 1e100


def _check_magnitude(log: JointLog) -> None:
    """LogError for a sample too large to fit (a joint without the limit that
    remove_out_of_range would have removed it by), before any overflow."""
    for name, a in (("q", log.q), ("v", log.v), ("tau", log.tau)):
        if a is None:
            continue
        big = np.abs(a) > MAX_MAGNITUDE
        if big.any():
            i, j = (int(x[0]) for x in np.nonzero(big))
            raise LogError(
                f"{log.source or 'log'}: {name} of {log.joint_names[j]} is "
                f"{a[i, j]:.3g} at t = {log.t[i]:.9g} ({int(big.any(axis=1).sum())} "
                f"rows above {MAX_MAGNITUDE:g}): too large to identify from, and "
                "the robot has no limit to remove such rows by"
            )


def _rmse(tau: np.ndarray, predicted: np.ndarray) -> np.ndarray:
    return np.sqrt(np.mean((tau - predicted) ** 2, axis=0))


def _method_result(
    fit, predicted, validation, t0: float, filtered, **extra
) -> MethodResult:
    """A method's MethodResult: its held-out torque RMSE on the validation log
    against the measured torque and, ``filtered`` = (filtered torque, filtered
    prediction), against the filtered one; its wall time since t0
    (time.perf_counter)."""
    return MethodResult(
        fit,
        _rmse(validation.tau, predicted),
        time.perf_counter() - t0,
        predicted,
        torque_rmse_filtered=_rmse(*filtered),
        **extra,
    )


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


#: smoothing["method"] of the two smoothers.
PARALLEL = "butterworth zero-phase parallel filtering"
LOCAL_CUBIC = "local cubic (q, v only)"

#: Huber's tuning constant (95 % efficiency under Gaussian noise) and the
#: pseudo-observation iterations of the robust fit.
HUBER_C = 1.345
HUBER_ITERATIONS = 6


def _smoothing(model, ident: JointLog, cutoff, half_width) -> dict:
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


def prepare_log(log: JointLog, model: IdentificationModel, joint_names=None):
    """The log as identify uses it: joint names mapped to the robot's
    (drakeft.logs.map_joint_names), stamps checked to be seconds, rows out of
    the robot's range removed, magnitudes checked. LogError otherwise."""
    log, _ = map_joint_names(log, model.joint_names, joint_names, robot=model.name)
    check_time_unit(log)
    robot = model.robot
    log = remove_out_of_range(
        log,
        robot.position_lower,
        robot.position_upper,
        robot.velocity_limit,
        robot.effort_limit,
    )
    _check_magnitude(log)
    return log


def check_cutoff(log: JointLog, cutoff: float) -> None:
    """LogError unless 0 < cutoff (Hz) < the log's Nyquist frequency."""
    nyquist = nyquist_hz(log.t)
    cutoff = float(cutoff)
    if not (math.isfinite(cutoff) and 0.0 < cutoff < nyquist):
        raise LogError(
            f"{log.source or 'log'}: --cutoff {cutoff:g} Hz: must be above 0 and "
            f"below the log's Nyquist frequency {nyquist:.4g} Hz (median step "
            f"{0.5e3 / nyquist:.3g} ms)"
        )


def score_log(model, log: JointLog, smoothing: dict, predictors: dict) -> dict:
    """The torque RMSE on a whole log (no split) of each predictor and of the
    nominal URDF, against the measured and the filtered torque.

    Args:
        predictors: name -> (theta, standard): standard parameters (all of
            model.parameter_names) if ``standard``, else base parameters.

    Returns:
        {"source", "samples", "duration_s", "removed_rows", "issues",
        "nominal": {...}, "methods": {name: {"torque_rmse",
        "torque_rmse_overall", "filtered": {...}}}}.
    """
    q, v, a, _ = states_at_stamps(log, smoothing)
    Y = model.regressor_batch(q, v, a)
    Yr = model.base.reduce(Y)
    tau_f, Yr_f, Y_f = filtered_validation(model, log, smoothing, full=True)

    def entry(pred, pred_f):
        rmse, rmse_f = _rmse(log.tau, pred), _rmse(tau_f, pred_f)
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
        "nominal": entry(Y @ model.theta_nominal, Y_f @ model.theta_nominal),
        "methods": methods,
    }


def states_at_stamps(log: JointLog, smoothing: dict):
    """(q, v, a, filtered tau), each (K, N), at the log's own stamps, smoothed
    as ``smoothing`` (an identification.json "smoothing" entry) says."""
    if smoothing["method"] == LOCAL_CUBIC:
        w = smoothing["half_width_s"]
        q, v, a = smoothed_states(log, w)
        return q, v, a, local_polynomial(log.t, log.tau, w, 3)[0]
    return parallel_filter(log, smoothing["cutoff_hz"]).at(log.t)


#: Iterations of the gap filling (_fill_gaps).
GAP_ITERATIONS = 2


def _fill_gaps(model, ident: JointLog, rows, full: bool):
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


def _huber(model, ident, rows, Yr, fit, lags: int):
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


def identify(
    log: JointLog | str | Path,
    robot,
    *,
    methods=METHODS,
    validate_fraction: float = 0.3,
    format: str | None = None,
    friction: bool = True,
    armature: bool = True,
    offset: bool = False,
    half_width: float | None = None,
    online_time_constant: float = 0.05,
    online_forgetting: float = 1e-3,
    model: IdentificationModel | None = None,
    joint_names=None,
    cutoff: float | None = None,
    robust: str | None = None,
    validate_log: JointLog | str | Path | None = None,
) -> IdentificationResult:
    """Identifies ``robot``'s dynamics from ``log`` with each of ``methods``.

    Args:
        log: a JointLog or a log file (read with drakeft.logs.read_log).
        robot: a robot name ("baxter", "panda"), a robot YAML, or a RobotSource.
        methods: any of "batch", "physical", "online" (or "all").
        validate_fraction: the held-out last part of the duration, in (0, 1).
        format: the log format for a file ("npz", "csv", "bag"; None: suffix).
        friction, armature, offset: include the viscous + Coulomb, armature and
            torque-offset columns.
        half_width: None (default): parallel filtering (drakeft.identification.
            smoothing); a number: the older zero-phase local cubic smoother of
            that half-width (s) on q and v only (model.default_half_width gives
            40 ms at 1 kHz).
        cutoff: the parallel filter's cut-off (Hz), below the log's Nyquist
            frequency; None: chosen by blocked cross-validation on the
            identification part (smoothing.choose_cutoff).
        robust: None, or "huber": a Huber loss on the measured torque for the
            batch and physical fits (see _huber), for torque spikes.
        validate_log: another log of the same robot (e.g. the task motion):
            every method is also scored on it (MethodResult.validation_log),
            next to the nominal URDF (IdentificationResult.other_log).
        online_time_constant: l of the online regressor's filter (s).
        online_forgetting: delta of the online estimator (1/s).
        model: a prebuilt IdentificationModel (overrides robot, friction, armature).
        joint_names: the robot joint of each log column (a list, log order) or
            {log name: robot name}; None: drakeft.logs.map_joint_names' rules
            (a log without names in the robot's order, common prefix/suffix).

    Raises:
        LogError: unreadable log, wrong joints, stamps that are not in seconds
            (drakeft.logs.check_time_unit), shorter than 1 s, a sample too large
            to fit on a joint without limits.
        ExcitationError: too little excitation (with the rank and the names).
        SolverError: the physical fit's solver failed (with its status).
    """
    start = time.perf_counter()
    if isinstance(methods, str):
        methods = METHODS if methods == "all" else (methods,)
    unknown = [m for m in methods if m not in METHODS]
    if unknown:
        raise ValueError(f"unknown methods {unknown}; use {METHODS} or 'all'")
    methods = [m for m in METHODS if m in methods]
    if robust not in (None, "huber"):
        raise ValueError(f"unknown robust loss {robust!r}; use None or 'huber'")
    if model is None:
        model = IdentificationModel(
            robot, friction=friction, armature=armature, offset=offset
        )
    if not isinstance(log, JointLog):
        log = read_log(log, format, joint_names=model.joint_names)
    log = prepare_log(log, model, joint_names)
    if log.duration < MIN_DURATION:
        raise LogError(
            f"the log is {log.duration:.3g} s long; identification needs at least "
            f"{MIN_DURATION:g} s"
        )
    other = None
    if validate_log is not None:
        if not isinstance(validate_log, JointLog):
            validate_log = read_log(validate_log, joint_names=model.joint_names)
        other = prepare_log(validate_log, model, joint_names)
    ident, val = log.split(validate_fraction)
    t0 = time.perf_counter()
    if other is not None and cutoff is not None:
        check_cutoff(other, cutoff)
    smoothing = _smoothing(model, ident, cutoff, half_width)
    if other is not None and smoothing["cutoff_hz"] is not None:
        check_cutoff(other, smoothing["cutoff_hz"])
    if smoothing["method"] == LOCAL_CUBIC:
        q, v, a = smoothed_states(ident, half_width)
        tau_fit = ident.tau
        rows = None
    else:
        rows = parallel_filter(
            ident, smoothing["cutoff_hz"], model=model, full="physical" in methods
        )
        ident, rows, filled = _fill_gaps(model, ident, rows, "physical" in methods)
        tau_fit = rows.tau
        smoothing.update(
            time_step_s=rows.time_step, stride=rows.stride, gap_samples_filled=filled
        )
    if rows is None:
        Y = model.regressor_batch(q, v, a)
        Yr = model.base.reduce(Y)
    else:
        Y, Yr = rows.Y, rows.Yr
    qv, vv, av, _ = states_at_stamps(val, smoothing)
    tau_vf, Yvr_f, Yv_f = filtered_validation(model, val, smoothing, full=True)
    Yv = model.regressor_batch(qv, vv, av)
    Yvr = model.base.reduce(Yv)
    nominal_pred = Yv @ model.theta_nominal
    preprocessing = time.perf_counter() - t0
    results: dict[str, MethodResult] = {}
    batch_fit = None
    online_rows = rows
    if methods == ["online"]:
        excitation = check_excitation(model, Yr.reshape(-1, model.base.num_base))
    if "batch" in methods or "physical" in methods:
        t0 = time.perf_counter()
        lags = 0 if rows is None else ROWS_PER_CUTOFF
        batch_fit = fit_linear(model, Yr, tau_fit, correlation_lags=lags)
        if robust is not None:
            batch_fit, tau_fit, online_rows = _huber(
                model, ident, rows, Yr, batch_fit, lags
            )
        batch_fit.extra["smoothing"] = smoothing["method"]
        if half_width is not None:
            batch_fit.extra["half_width_s"] = half_width
        excitation = {k: batch_fit.extra[k] for k in ("rank", "condition")}
        if "batch" in methods:
            results["batch"] = _method_result(
                batch_fit, Yvr @ batch_fit.values, val, t0,
                (tau_vf, Yvr_f @ batch_fit.values),
            )  # fmt: skip
    if "physical" in methods:
        from drakeft.identification.physical import fit_physical

        t0 = time.perf_counter()
        theta, fit = fit_physical(model, Y, tau_fit, batch_fit.residual_rms)
        if robust is not None:
            fit.extra["robust"] = batch_fit.extra["robust"]
        results["physical"] = _method_result(
            fit, Yv @ theta, val, t0, (tau_vf, Yv_f @ theta), theta=theta
        )
    if "online" in methods:
        from drakeft.identification.online import replay

        t0 = time.perf_counter()
        replayed = ident
        if online_rows is not None:  # filtered states, decimated stamps
            replayed = online_rows.replay_log(ident)
        fit, history = replay(
            model,
            replayed,
            time_constant=online_time_constant,
            forgetting=online_forgetting,
        )
        fit.extra["replayed"] = (
            "the parallel-filtered rows" if rows is not None else "the log"
        )
        fit.residual_rms = _rmse(tau_fit, Yr @ fit.values)  # filtered rows
        results["online"] = _method_result(
            fit, Yvr @ fit.values, val, t0, (tau_vf, Yvr_f @ fit.values),
            history=history,
        )  # fmt: skip
    other_log = None
    if other is not None:
        predictors = {
            name: (r.theta, True) if r.theta is not None else (r.fit.values, False)
            for name, r in results.items()
        }
        other_log = score_log(model, other, smoothing, predictors)
        for name, r in results.items():
            r.validation_log = other_log["methods"][name]
    return IdentificationResult(
        other_log=other_log,
        robot=model.name,
        model=model,
        log=log,
        identification_log=ident,
        validation_log=val,
        methods=results,
        nominal_rmse=_rmse(val.tau, nominal_pred),
        nominal_predicted=nominal_pred,
        excitation=excitation,
        preprocessing_time_s=preprocessing,
        wall_time_s=time.perf_counter() - start,
        validate_fraction=float(validate_fraction),
        smoothing=smoothing,
        nominal_rmse_filtered=_rmse(tau_vf, Yv_f @ model.theta_nominal),
    )


smoothing_settings = _smoothing  # public alias (helper cli)
