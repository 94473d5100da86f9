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

  * forgetting delta = min(2, 2 r^2 / T_s), r = FLOOR_RATIO. For constant
    parameters, forgetting buys nothing but costs samples: the exponentially
    weighted least squares of memory 1/delta has the variance of 2/delta
    seconds of samples, so its error is sqrt(delta T_s / 2) times the batch
    floor on the T_s settled seconds, whatever the noise level (both scale
    with sigma). The paper's delta = 2 over T_s = 25 s gives 5x (5.5x
    measured in the benchmark); r = 1.25 gives delta = 0.125 1/s.
  * initial_information eta = min(1, beta lambda_min(G) e^{delta T} / delta):
    the prior eta e^{-delta T} I left at the end biases the estimate by about
    eta e^{-delta T} / lambda_min(U), with U ~ G / delta, G the time average
    of S^T S along the reference (computed here, on REFERENCE_SAMPLES samples of
    one period, with the estimator's base columns, friction included, times the
    filter's gain 1 / (1 + (omega l)^2) for the filtered form). beta =
    PRIOR_BIAS keeps that bias at 1e-4, 1/100 of the 1 % acceptance.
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

from drakeft import validation as v

__all__ = [
    "FLOOR_RATIO",
    "MOTION_RESOLUTION_FRACTION",
    "PAPER_ESTIMATOR",
    "PRIOR_BIAS",
    "REFERENCE_SAMPLES",
    "auto_settings",
    "resolve_auto_settings",
]

#: The paper's estimator settings (Section V-B; eta and l are drakeft's).
PAPER_ESTIMATOR = dict(
    forgetting=2.0, initial_information=1.0, filter_time_constant=0.01
)
#: Accepted ratio of the online error to the settled batch floor (noise only).
FLOOR_RATIO = 1.25
#: Relative bias of the decayed prior at the end of the run.
PRIOR_BIAS = 1e-4
#: Samples of one reference period for omega_rms and G.
REFERENCE_SAMPLES = 200
#: An encoder step must be below this fraction of every joint's motion.
MOTION_RESOLUTION_FRACTION = 0.01

_FIELDS = ("forgetting", "initial_information", "filter_time_constant")


def _any(x) -> bool:
    return bool(np.any(np.asarray(x, float) != 0))


def _noisy(sensors) -> bool:
    return (
        _any(sensors.torque_noise_sigma)
        or _any(sensors.encoder_resolution)
        or sensors.velocity is not True
    )


def _reference(config, num: int = REFERENCE_SAMPLES):
    from drakeft.excitation import FourierExcitation
    from drakeft.experiments.dynamic.config import excitation_path

    ex = FourierExcitation.load(excitation_path(config))
    t = np.linspace(0.0, ex.period, num, endpoint=False)
    return ex.evaluate_batch(t)


_GRAM_CACHE: dict = {}


def _lambda_min_gram(config, q, v_, a) -> float:
    """lambda_min of the time average of S^T S along the reference (the
    estimator's base columns, joint terms included)."""
    from drakeft.experiments.dynamic.gains import robot_of
    from drakeft.experiments.dynamic.joint_terms import joint_terms
    from drakeft.experiments.robot import robot_key

    robot = robot_of(config)
    terms = joint_terms(config, robot)
    key = (
        robot_key(robot.model.config),
        str(config.excitation_file),
        repr(config.friction),
        tuple(config.armature),
        config.model_reduction,
    )
    if key not in _GRAM_CACHE:
        if terms.model is not None:
            Y = terms.model.regressor_batch(q, v_, a)
            cols = None if terms.base is None else terms.base.column_indices
        else:
            Y = robot.model.regressor.regressor_batch(q, v_, a)
            base = robot.base if config.model_reduction else None
            cols = None if base is None else base.column_indices
        if cols is not None:
            Y = Y[:, :, cols]
        G = np.einsum("kni,knj->ij", Y, Y) / len(q)
        _GRAM_CACHE[key] = float(np.linalg.eigvalsh(0.5 * (G + G.T))[0])
    return _GRAM_CACHE[key]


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


def resolve_auto_settings(config) -> tuple:
    """(config with its unset estimator fields chosen, auto_settings).

    auto_settings is {"estimator.FIELD": {"value", "reason"}} for each field
    chosen by the rule (module docstring); {} in the ideal world (the paper's
    values) or when nothing was left unset.

    Raises:
        drakeft.validation.FieldError: a declared sensor set the rule cannot
            serve (an encoder coarser than the motion).
    """
    from drakeft.experiments.dynamic.config import (
        DynamicFiniteTime,
        real_signals,
        resolved_regressor,
    )

    e = config.estimator
    if not isinstance(e, DynamicFiniteTime):
        return config, {}
    unset = [f for f in _FIELDS if getattr(e, f) is None]
    if not real_signals(config):
        if not unset:
            return config, {}
        chosen = {f: PAPER_ESTIMATOR[f] for f in unset}
        return dataclasses.replace(
            config, estimator=dataclasses.replace(e, **chosen)
        ), {}
    q, qd, qdd = _reference(config)
    noisy = _noisy(config.sensors)
    if _any(config.sensors.encoder_resolution):
        _check_encoder(config, q)
    if not unset:
        return config, {}
    values, auto = {}, {}
    if not noisy:
        for f in unset:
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
        if e.forgetting is None:
            delta = min(PAPER_ESTIMATOR["forgetting"], 2.0 * FLOOR_RATIO**2 / span)
            values["forgetting"] = delta
            auto["forgetting"] = (
                f"measurement noise: 2 r^2 / T_s with r = {FLOOR_RATIO:g} (the "
                f"online error about r x the batch floor of the T_s = {span:g} s "
                "settled window)"
            )
        else:
            delta = e.forgetting
        if e.initial_information is None:
            lam = _lambda_min_gram(config, q, qd, qdd)
            if resolved_regressor(config) == "filtered":
                lam /= 1.0 + (omega * l_f) ** 2
            eta = min(
                PAPER_ESTIMATOR["initial_information"],
                PRIOR_BIAS
                * lam
                * math.exp(min(delta * config.duration, 700.0))
                / delta,
            )
            values["initial_information"] = eta
            auto["initial_information"] = (
                f"measurement noise: the prior left at {config.duration:g} s "
                f"biases the estimate by {PRIOR_BIAS:g} (lambda_min of the "
                f"reference's information {lam:.3g} per second)"
            )
    resolved = dataclasses.replace(config, estimator=dataclasses.replace(e, **values))
    return resolved, {
        f"estimator.{f}": {"value": values[f], "reason": auto[f]}
        for f in _FIELDS
        if f in values
    }


def auto_settings(config) -> dict:
    """{field: {"value", "reason"}} of the fields the rule chooses for ``config``."""
    return resolve_auto_settings(config)[1]
