"""Estimator settings of a dynamic run chosen from its declared signals (issue 20).

A DynamicFiniteTime field left out (None) is chosen here; a field that is set
is never changed. The reasoning is in docs/real_signals_defaults.md; in short,
with T_s the settled window of the metrics (duration - min(5 s, duration/2)):

- ideal world (ideal ``sensors``, no ``friction``, no ``armature``): the
  paper's values, forgetting 2 1/s, initial_information 1, filter time
  constant 0.01 s. Nothing is reported as chosen (the paper's run is
  unchanged);
- declared joint terms, exact measurements (no torque noise, no encoder
  quantization, the robot's own velocity): the same values, reported as
  chosen. Exact data make every forgetting converge; 2 1/s forgets the
  start-up transient fastest;
- declared measurement noise (torque noise, encoder quantization or an
  estimated velocity):

  * sensors.velocity_window (a velocity estimated by a stencil, the window
    unset): the window of least predicted mean square velocity error,
    quantization noise + the stencil's truncation bias along the reference
    (drakeft.experiments.dynamic.velocity_window); a set window is kept;
  * start_time t_s: 0 with the robot's velocity; with a velocity estimated
    from the encoders, T - T_s (the settled window's start, 5 s of a 30-s
    run; 0 with the fused regressor or a set forgetting, whose memory is
    over [0, T]): the accumulation leaves the start-up out. Its samples are biased,
    not only noisy: the window's truncation error (about d^2 / 10 times the
    jerk for degree 1) times the start-up transient's large jerk is a
    regressor error no later sample averages away.
    Measured (Baxter, 20 bits, Savitzky-Golay, 0.02 N m, 30 s): from t = 0
    the estimate ended at 4.6x its settled floor whatever the prior (4.4x
    with a 100x smaller one); from 5 s, 1.4x. The cost: the estimator (and
    the controller's use of it) starts 5 s later, so the tracking error of
    the first seconds after 5 s is larger (docs/real_signals_defaults.md).
    A start derived from the start-up jerk's decay (2d + ln(J_0 / J_ref) /
    lambda, 1.25-1.58 s on the three arms) was tried and is not used: it
    hands the estimator's first estimates to a controller still in its own
    adaptation transient (Baxter, 20 bits, 0.02 N m: diverged at 1.65 s).
  * forgetting delta = min(2, 1 / (T - t_s)): a memory as long as the
    accumulation (an estimated velocity accumulated from t = 0, i.e. a set
    start_time 0: TRANSIENT_FORGETTING / T_s, which forgets the start-up to
    e^-3, the previous rule: 4.6x the floor on that cell). For constant
    parameters, forgetting buys nothing but costs samples: the exponentially
    weighted least squares over [t_s, T] has the variance of
    N_eff = (2 / delta) tanh(delta (T - t_s) / 2) seconds of samples, so its
    error is about sqrt(T_s / N_eff) times the batch floor on the T_s
    settled seconds, whatever the noise level (both scale with
    sigma). All it must forget is the prior eta I (and the start-up transient
    of the filters); delta (T - t_s) = 1 keeps N_eff = 0.92 (T - t_s) while
    the prior still decays by e^-1. The paper's delta = 2 over T = 30 s gives
    N_eff = 1 s: 5x the floor (5.5x measured in the benchmark). A larger
    delta only pays when the parameters change (a payload): the estimate
    then re-converges within about 1/delta, so a user tracking a change sets
    ``forgetting``.
  * initial_information eta = min(1, lambda_min(G) t_0): the prior weighs as
    much as t_0 seconds of the reference's information in its weakest
    direction (G the time average of S^T S along the reference, computed here
    on REFERENCE_SAMPLES samples of one period with the estimator's base
    columns, friction included, times the filter's gain 1 / (1 + (omega l)^2)
    for the filtered form). The prior keeps the first estimates Q B_c bounded
    while the data are few (the controller reads them from t = 0), and a long
    memory keeps whatever those first seconds did to the closed loop. For
    white torque noise the regularized estimate errs, in the weakest
    direction, by at most sigma_tau sqrt(h_e / eta) / 2 (h_e the estimator
    period), so the same bound needs eta proportional to sigma_tau^2:
    t_0 = PRIOR_TIME (sigma_tau / PRIOR_SIGMA)^2 (at least MIN_PRIOR_TIME)
    (at least MIN_PRIOR_TIME). A velocity estimated from the encoders and
    accumulated from t = 0 (a set start_time 0) is not white noise through
    the start-up (the window starts on an at-rest history, then the
    transient): its t_0 is at least PRIOR_TIME whatever sigma_tau. Measured
    (30-s runs, accumulated from t = 0): Baxter, 14-bit, Savitzky-Golay,
    0.2 N m: t_0 = 5 ms diverged in 5 s, 34 and 50 ms did not; 14 bits at
    0.02 N m: 5.9 ms diverged, 50-72 ms did not. Accumulated from t_s = 5 s,
    the same 14-bit, 0.02 N m cell with the white-noise t_0 = 0.5 ms ended
    at 1.01x its floor. What the prior leaves at T biases the estimate by at
    most eta e^{-delta m} / lambda_min(U), U = G (1 - e^{-delta m}) / delta,
    m = T - t_s, i.e. t_0 delta / (e^{delta m} - 1) (worst case: the whole
    parameter vector along the weakest direction), printed with the choice.
  * filter_time_constant l = 1 / omega_rms, omega_rms^2 = E|qddot_d|^2 /
    E|qdot_d|^2 of the reference. A velocity error dv enters the filtered
    (momentum) regressor as M dv / l, unfiltered, while the excitation is
    attenuated as 1 / sqrt(1 + (omega l)^2): their ratio improves with l up to
    omega l ~ 1 and no further; white torque noise, filtered, falls as
    sqrt(h / 2 l) while the excitation falls as 1 / (omega l) beyond it: the
    ratio is best at omega l = 1.

Bad input (a declared sensor set the rule cannot serve): an encoder coarser
than MOTION_RESOLUTION_FRACTION of a joint's motion along the reference is a
one-line error naming ``sensors.encoder_resolution`` and the largest value
that works. (A velocity window shorter than two periods is rejected by the
sensors' own check.)

Layer: builders (numpy only).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from drakeft import schema as v
from drakeft.experiments.dynamic.estimators import PAPER_ESTIMATOR, DynamicFiniteTime
from drakeft.experiments.dynamic.paths import excitation_path
from drakeft.experiments.dynamic.signals import real_signals, resolved_regressor
from drakeft.experiments.dynamic.velocity_window import choose_velocity_window
from drakeft.systems.sensors.delayed_velocity import STENCILS

__all__ = [
    "MEMORY_RUNS",
    "MOTION_RESOLUTION_FRACTION",
    "PAPER_ESTIMATOR",
    "MIN_PRIOR_TIME",
    "PRIOR_SIGMA",
    "PRIOR_TIME",
    "TRANSIENT_FORGETTING",
    "REFERENCE_SAMPLES",
    "auto_settings",
    "noisy_signals",
    "resolve_auto_settings",
]

#: delta T of the forgetting under measurement noise (the memory 1/delta is
#: the run's length T divided by this).
MEMORY_RUNS = 1.0
#: delta T_s with an estimated velocity accumulated from t = 0 (a set
#: start_time 0, e.g. the campaign's estimators): the start-up's biased
#: samples weigh e^-3 at the end.
TRANSIENT_FORGETTING = 3.0
#: Seconds of the weakest direction's information the prior weighs (t_0) at
#: the effective torque noise PRIOR_SIGMA (N m); t_0 scales with sigma_e^2.
PRIOR_TIME = 0.05
PRIOR_SIGMA = 0.2
#: The least t_0 (s) (exact torques, the robot's velocity, fine encoders).
MIN_PRIOR_TIME = 1e-4
#: Samples of one reference period for omega_rms and G.
REFERENCE_SAMPLES = 200
#: An encoder step must be below this fraction of every joint's motion.
MOTION_RESOLUTION_FRACTION = 0.01

_FIELDS = ("forgetting", "initial_information", "filter_time_constant", "start_time")


def _any(x) -> bool:
    return bool(np.any(np.asarray(x, float) != 0))


def noisy_signals(sensors) -> bool:
    """True when a sensors block declares a model that is not the ideal
    world's: torque noise, encoder quantization, or a velocity not the
    robot's own."""
    return (
        _any(sensors.torque_noise_sigma)
        or _any(sensors.encoder_resolution)
        or sensors.velocity is not True
    )


def _reference(config, num: int = REFERENCE_SAMPLES):
    from drakeft.excitation import FourierExcitation

    ex = FourierExcitation.load(excitation_path(config))
    t = np.linspace(0.0, ex.period, num, endpoint=False)
    return ex.evaluate_batch(t)


_GRAM_CACHE: dict = {}


def _lambda_min_gram(config, q, v_, a) -> float:
    """lambda_min of the time average of S^T S along the reference (the
    estimator's base columns, joint terms included)."""
    from drakeft.experiments.dynamic.joint_model import estimator_model
    from drakeft.experiments.robot import experiment_robot, robot_key

    # The run's robot (drakeft.experiments.dynamic.build.robot_of).
    robot = experiment_robot(config.robot, config.base_samples, config.base_seed)
    key = (
        robot_key(robot.model.config),
        str(config.excitation_file),
        repr(config.friction),
        tuple(config.armature),
        config.model_reduction,
    )
    if key not in _GRAM_CACHE:
        model, base = estimator_model(config, robot)
        if model is not None:
            Y = model.regressor_batch(q, v_, a)
            cols = None if base is None else base.column_indices
        else:
            Y = robot.model.regressor.regressor_batch(q, v_, a)
            base = robot.base if config.model_reduction else None
            cols = None if base is None else base.column_indices
        if cols is not None:
            Y = Y[:, :, cols]
        G = np.einsum("kni,knj->ij", Y, Y) / len(q)
        _GRAM_CACHE[key] = float(np.linalg.eigvalsh(0.5 * (G + G.T))[0])
    return _GRAM_CACHE[key]


def torque_noise(config, n: int) -> float:
    """sigma_tau (N m), the RMS over the joints of the declared torque noise."""
    tau = np.broadcast_to(np.asarray(config.sensors.torque_noise_sigma, float), (n,))
    return math.sqrt(float(np.mean(tau**2)))


def _check_encoder(config, q) -> None:
    res = np.broadcast_to(
        np.asarray(config.sensors.encoder_resolution, float), (q.shape[1],)
    )
    motion = q.max(axis=0) - q.min(axis=0)
    limit = MOTION_RESOLUTION_FRACTION * motion
    bad = np.flatnonzero(res > limit)
    if bad.size:
        i = int(bad[0])
        raise v.FieldError(
            "sensors.encoder_resolution",
            f"at most {limit[i]:.3g} rad (1/{1 / MOTION_RESOLUTION_FRACTION:g} of "
            f"joint {i + 1}'s motion along the reference, {motion[i]:.3g} rad; a "
            "coarser encoder cannot serve the estimator)",
            float(res[i]),
        )


def _check_start_time(config) -> None:
    st = config.estimator.start_time
    if st is None:
        return
    if not (
        isinstance(st, int | float)
        and not isinstance(st, bool)
        and math.isfinite(st)
        and 0 <= st < config.duration
    ):
        raise v.FieldError(
            "estimator.start_time",
            f"a time in [0, duration = {config.duration:g}) s",
            st,
        )
    if st > 0 and resolved_regressor(config) == "fused":
        raise v.FieldError(
            "estimator.start_time",
            "0 with the fused regressor (set estimator.regressor: filtered or "
            "acceleration to start the accumulation later)",
            st,
        )


def resolve_auto_settings(config) -> tuple:
    """(config with its unset estimator fields chosen, auto_settings).

    auto_settings is {"estimator.FIELD": {"value", "reason"}} for each field
    chosen by the rule (module docstring); {} in the ideal world (the paper's
    values) or when nothing was left unset.

    Raises:
        drakeft.validation.FieldError: a declared sensor set the rule cannot
            serve (an encoder coarser than the motion).
    """
    e = config.estimator
    if not isinstance(e, DynamicFiniteTime):
        return config, {}
    unset = [f for f in _FIELDS if getattr(e, f) is None]
    _check_start_time(config)
    if not real_signals(config):
        if not unset:
            return config, {}
        chosen = {f: PAPER_ESTIMATOR[f] for f in unset if f in PAPER_ESTIMATOR}
        return dataclasses.replace(
            config, estimator=dataclasses.replace(e, **chosen)
        ), {}
    q, qd, qdd = _reference(config)
    noisy = noisy_signals(config.sensors)
    if _any(config.sensors.encoder_resolution):
        _check_encoder(config, q)
    config, sensor_auto = _resolve_window(config)
    if not unset:
        return config, sensor_auto
    values, auto = {}, {}
    if not noisy:
        for f in unset:
            if f not in PAPER_ESTIMATOR:
                continue  # start_time: None is 0, the paper's
            values[f] = PAPER_ESTIMATOR[f]
            auto[f] = (
                "exact measurements (no torque noise, no encoder quantization, "
                "the robot's velocity): the paper's value"
            )
    else:
        span = config.duration - min(5.0, 0.5 * config.duration)
        omega = math.sqrt(float(np.sum(qdd**2)) / float(np.sum(qd**2)))
        if e.filter_time_constant is None:
            l_f = max(1.0 / omega, 2.0 * config.time_step)
            values["filter_time_constant"] = l_f
            auto["filter_time_constant"] = (
                f"measurement noise: 1/omega_rms of the reference (omega_rms = "
                f"{omega:.3g} rad/s), where the filtered excitation is largest "
                "against the velocity and torque noise"
            )
        else:
            l_f = e.filter_time_constant
        estimated = config.sensors.velocity is not True
        if e.start_time is None:
            # An estimated velocity: leave the start-up transient out.
            # Not with the fused regressor (it accumulates from t = 0), nor
            # with a set forgetting (the user chose a memory over [0, T]).
            split = resolved_regressor(config) != "fused"
            late = estimated and split and e.forgetting is None
            if late:
                start = config.duration - span
                auto["start_time"] = (
                    "measurement noise, estimated velocity: the accumulation "
                    f"starts at the settled window, T - T_s = {start:g} s; the "
                    "start-up transient's samples are biased (the window's "
                    "truncation times its large jerk), not only noisy, and an "
                    "earlier start hands the estimate to a controller still in its "
                    "own adaptation transient (docs/real_signals_defaults.md: "
                    "Baxter, 20 bits, 0.02 N m, from 1.5 s: diverged at 1.65 s)"
                )
            else:
                start = 0.0
                auto["start_time"] = (
                    "measurement noise: from t = 0 (the robot's velocity: the "
                    "start-up samples are as good as the others; the fused "
                    "regressor and a set forgetting accumulate from t = 0)"
                )
            values["start_time"] = start
        else:
            start = e.start_time
        memory = config.duration - start  # the accumulation's length
        through_start_up = estimated and start == 0.0
        if e.forgetting is None:
            if through_start_up:  # forget the start-up's biased samples
                delta = min(PAPER_ESTIMATOR["forgetting"], TRANSIENT_FORGETTING / span)
                why = (
                    f"measurement noise, estimated velocity accumulated from t = 0: "
                    f"{TRANSIENT_FORGETTING:g} / T_s, the start-up transient weighs "
                    f"e^-{TRANSIENT_FORGETTING:g} at the end"
                )
            else:
                delta = min(PAPER_ESTIMATOR["forgetting"], MEMORY_RUNS / memory)
                why = (
                    f"measurement noise: {MEMORY_RUNS:g} / (duration - start_time), "
                    "a memory as long as the accumulation"
                )
            n_eff = 2.0 / delta * math.tanh(0.5 * delta * memory)
            values["forgetting"] = delta
            auto["forgetting"] = (
                why
                + f" (constant parameters; {n_eff:.3g} s of effective samples, about "
                f"{math.sqrt(span / n_eff):.2f}x the batch floor of the T_s = "
                f"{span:g} s settled window)"
            )
        else:
            delta = e.forgetting
        if e.initial_information is None:
            lam = _lambda_min_gram(config, q, qd, qdd)
            if resolved_regressor(config) == "filtered":
                lam /= 1.0 + (omega * l_f) ** 2
            sigma = torque_noise(config, q.shape[1])
            scale = (sigma / PRIOR_SIGMA) ** 2
            if through_start_up:  # an estimated velocity, from t = 0
                scale = max(1.0, scale)
            t_0 = max(MIN_PRIOR_TIME, PRIOR_TIME * scale)
            eta = min(PAPER_ESTIMATOR["initial_information"], t_0 * lam)
            decay = math.expm1(min(delta * memory, 700.0))
            values["initial_information"] = eta
            auto["initial_information"] = (
                f"measurement noise: {t_0:.3g} s of the reference's information "
                f"in its weakest direction ({lam:.3g} per second; {PRIOR_TIME:g} s "
                f"x max(1 if an estimated velocity is accumulated from t = 0, "
                f"(sigma_tau / {PRIOR_SIGMA:g} N m)^2), sigma_tau = {sigma:.3g} N m), "
                f"to keep the first estimates bounded; at {config.duration:g} s "
                f"its bias is at most {eta * delta / (lam * decay):.2g}"
            )
    resolved = dataclasses.replace(config, estimator=dataclasses.replace(e, **values))
    return resolved, {
        **sensor_auto,
        **{
            f"estimator.{f}": {"value": values[f], "reason": auto[f]}
            for f in _FIELDS
            if f in values
        },
    }


def _resolve_window(config) -> tuple:
    """(config with an unset ``sensors.velocity_window`` chosen, its
    auto_settings entry): the rule of drakeft.experiments.dynamic.velocity_window
    for a velocity estimated by a stencil; a set window is kept."""
    s = config.sensors
    if s.velocity not in STENCILS or s.velocity_window is not None:
        return config, {}
    from drakeft.excitation import FourierExcitation

    path = excitation_path(config)
    choice = choose_velocity_window(
        FourierExcitation.load(path),
        config.time_step,
        s.encoder_resolution,
        s.velocity,
        s.velocity_degree,
        key=str(path),
    )
    sensors = dataclasses.replace(s, velocity_window=choice.window)
    return dataclasses.replace(config, sensors=sensors), {
        "sensors.velocity_window": {
            "value": choice.window,
            "reason": choice.reason(s.velocity, s.velocity_degree),
        }
    }


def auto_settings(config) -> dict:
    """{field: {"value", "reason"}} of the fields the rule chooses for ``config``."""
    return resolve_auto_settings(config)[1]
