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

import time
from pathlib import Path

from drakeft.identification.batch import check_excitation, fit_linear
from drakeft.identification.model import IdentificationModel, smoothed_states
from drakeft.identification.preparation import (
    MAX_MAGNITUDE,
    MIN_DURATION,
    check_cutoff,
    prepare_log,
)
from drakeft.identification.results import IdentificationResult, MethodResult
from drakeft.identification.robust import (
    GAP_ITERATIONS,
    HUBER_C,
    HUBER_ITERATIONS,
    fill_gaps,
    huber_fit,
)
from drakeft.identification.scoring import (
    LOCAL_CUBIC,
    PARALLEL,
    choose_smoothing,
    filtered_validation,
    method_result,
    score_log,
    states_at_stamps,
    torque_rmse,
)
from drakeft.identification.smoothing import ROWS_PER_CUTOFF, parallel_filter
from drakeft.identification.stribeck import (
    choose_stribeck,
    corrected,
    stribeck_torque,
)
from drakeft.logs import JointLog, LogError, read_log

__all__ = [
    "GAP_ITERATIONS",
    "HUBER_C",
    "HUBER_ITERATIONS",
    "LOCAL_CUBIC",
    "MAX_MAGNITUDE",
    "METHODS",
    "MIN_DURATION",
    "PARALLEL",
    "IdentificationResult",
    "MethodResult",
    "check_cutoff",
    "choose_smoothing",
    "filtered_validation",
    "identify",
    "prepare_log",
    "score_log",
    "states_at_stamps",
]

#: Identification methods, in the order they run.
METHODS = ("batch", "physical", "online")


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
            identification part (cutoff.choose_cutoff).
        robust: None, or "huber": a Huber loss on the measured torque for the
            batch and physical fits (see huber_fit), for torque spikes.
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
    stribeck = None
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
    v_c = model.coulomb_velocity
    t0 = time.perf_counter()
    if other is not None and cutoff is not None:
        check_cutoff(other, cutoff)
    smoothing = choose_smoothing(model, ident, cutoff, half_width)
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
        ident, rows, filled = fill_gaps(model, ident, rows, "physical" in methods)
        tau_fit = rows.tau
        smoothing.update(
            time_step_s=rows.time_step, stride=rows.stride, gap_samples_filled=filled
        )
        if model.friction:  # stick-slip: a Stribeck term if the data want one
            stribeck = choose_stribeck(model, rows)
            smoothing["stribeck"] = stribeck
            if stribeck["velocity_rad_s"] is not None:
                ident = corrected(ident, stribeck, rows.at(ident.t)[1], v_c)
                rows = parallel_filter(
                    ident, rows.cutoff_hz, rows.stride, model=model,
                    full="physical" in methods,
                )  # fmt: skip
                tau_fit = rows.tau
    if rows is None:
        Y = model.regressor_batch(q, v, a)
        Yr = model.base.reduce(Y)
    else:
        Y, Yr = rows.Y, rows.Yr
    qv, vv, av, _ = states_at_stamps(val, smoothing)
    tau_vf, Yvr_f, Yv_f = filtered_validation(model, val, smoothing, full=True)
    # every prediction adds the Stribeck torque (zero without a term), at the
    # stamps and through the filter (F(tau) - F(tau without it))
    sv = stribeck_torque(stribeck, vv, v_c)
    sv_f = 0.0 * tau_vf
    if stribeck and stribeck["velocity_rad_s"] is not None:
        val_c = corrected(val, stribeck, vv, v_c)
        sv_f = tau_vf - filtered_validation(model, val_c, smoothing, full=False)[0]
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
            batch_fit, tau_fit, online_rows = huber_fit(
                model, ident, rows, Yr, batch_fit, lags
            )
        batch_fit.extra["smoothing"] = smoothing["method"]
        if half_width is not None:
            batch_fit.extra["half_width_s"] = half_width
        excitation = {k: batch_fit.extra[k] for k in ("rank", "condition")}
        if "batch" in methods:
            results["batch"] = method_result(
                batch_fit, Yvr @ batch_fit.values + sv, val, t0,
                (tau_vf, Yvr_f @ batch_fit.values + sv_f),
            )  # fmt: skip
    if "physical" in methods:
        from drakeft.identification.physical import fit_physical

        t0 = time.perf_counter()
        theta, fit = fit_physical(model, Y, tau_fit, batch_fit.residual_rms)
        if robust is not None:
            fit.extra["robust"] = batch_fit.extra["robust"]
        results["physical"] = method_result(
            fit, Yv @ theta + sv, val, t0, (tau_vf, Yv_f @ theta + sv_f), theta=theta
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
        fit.residual_rms = torque_rmse(tau_fit, Yr @ fit.values)  # filtered rows
        results["online"] = method_result(
            fit, Yvr @ fit.values + sv, val, t0, (tau_vf, Yvr_f @ fit.values + sv_f),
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
        nominal_rmse=torque_rmse(val.tau, nominal_pred),
        nominal_predicted=nominal_pred,
        excitation=excitation,
        preprocessing_time_s=preprocessing,
        wall_time_s=time.perf_counter() - start,
        validate_fraction=float(validate_fraction),
        smoothing=smoothing,
        nominal_rmse_filtered=torque_rmse(tau_vf, Yv_f @ model.theta_nominal),
    )
