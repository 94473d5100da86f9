"""The composite controller's unset settings (``controller: !Composite`` with
``forgetting`` or ``filter_time_constant`` left out), chosen from the
declared signals.

The composite law's prediction-error part is a forgetting least squares on
the samples of a regressor block (Slotine and Li 1989), the same measurement
model as the FT estimator's: its filter time constant l and its memory trade
off against the velocity and torque noise as the estimator's do
(docs/real_signals_defaults.md, section 3). The rule:

- exact measurements (no torque noise, no encoder quantization, the robot's
  velocity; friction and armature allowed): the law's defaults, l = 0.02 s
  and lambda_0 = 5 1/s (measured: 1.05x the frictionless tracking with
  friction on Baxter, docs/real_signals_defaults.md section 1);
- noisy measurements: the estimator rule's choice for the same config
  (drakeft.experiments.dynamic.auto.resolve_auto_settings on this config
  with a DynamicFiniteTime estimator of the composite's regressor):
  l = 1 / omega_rms of the reference and lambda_0 = the rule's forgetting
  delta = min(2, 1 / (T - t_s)), the memory of the settled window (t_s = T -
  5 s with an estimated velocity, 0 with the robot's). The composite law
  accumulates from t = 0 (it has no start time), but its lambda_0 is also the
  growth rate of P, the tracking term's gain: a faster forgetting destabilizes
  the sampled loop before it shortens the memory usefully. Measured on Baxter
  (17-bit encoders, Savitzky-Golay velocity over 4 ms, 0.05 N m, no
  friction, 10 s, filtered regressor; relative inertial error at 10 s,
  tracking RMSE after 5 s): the defaults (l = 0.02 s, lambda_0 = 5) 0.77 and
  1.0e-2 rad; l = 1 / omega_rms = 0.44 s with lambda_0 = 5: 0.14 and
  1.4e-3 rad; with lambda_0 = 2: diverged; 0.6 (the rule's 3 / T_s for
  samples from t = 0): 1.4e-3 and 1.0e-2 rad; 0.2 (this rule): 2.6e-3 and
  2.2e-3 rad (the estimator beside it: 8.3e-4, its settled floor 6.3e-4).
  Panda, friction, lambda_0 = 0.2 / 0.1: 7.4e-4 / 1.4e-3 and 1.1e-4 /
  1.3e-4 rad (load 7.9-9.0).

A field the user sets is used as is. ``drakeft run`` prints each chosen
value and metrics.json records it under ``auto_settings``
("controller.FIELD"), except in the ideal world (nothing to choose: the
paper's setup, no entry), as for the estimator's fields.

Layer: builders.
"""

from __future__ import annotations

import dataclasses

from drakeft.experiments.dynamic.auto import noisy_signals
from drakeft.experiments.dynamic.controllers import Composite
from drakeft.experiments.dynamic.estimators import DynamicFiniteTime
from drakeft.experiments.dynamic.signals import real_signals
from drakeft.online.controllers.composite import COMPOSITE_FORGETTING

__all__ = [
    "COMPOSITE_FILTER_TIME_CONSTANT",
    "composite_auto_settings",
    "resolve_composite_settings",
]

#: l of the composite law's filtered regressor with exact measurements (s).
COMPOSITE_FILTER_TIME_CONSTANT = 0.02
_FIELDS = ("forgetting", "filter_time_constant")
_IDEAL = {
    "forgetting": COMPOSITE_FORGETTING,
    "filter_time_constant": COMPOSITE_FILTER_TIME_CONSTANT,
}


def resolve_composite_settings(config) -> tuple:
    """(config with the composite controller's unset fields chosen,
    auto_settings {"controller.FIELD": {"value", "reason"}}); ``config``
    itself and {} for another controller or when nothing is unset."""
    from drakeft.experiments.dynamic.auto import resolve_auto_settings

    c = config.controller
    if not isinstance(c, Composite):
        return config, {}
    unset = [f for f in _FIELDS if getattr(c, f) is None]
    if not unset:
        return config, {}
    auto = {}
    if not noisy_signals(config.sensors):
        values = {f: _IDEAL[f] for f in unset}
        if real_signals(config):
            for f in unset:
                auto[f"controller.{f}"] = dict(
                    value=values[f],
                    reason="exact measurements: the composite law's default",
                )
    else:
        regressor = "acceleration" if c.regressor == "acceleration" else "filtered"
        probe = dataclasses.replace(
            config, estimator=DynamicFiniteTime(regressor=regressor)
        )
        e = resolve_auto_settings(probe)[0].estimator
        chosen = dict(forgetting=e.forgetting, filter_time_constant=None)
        chosen["filter_time_constant"] = (
            e.filter_time_constant
            if c.regressor == "filtered"
            else _IDEAL["filter_time_constant"]  # fmt: skip
        )
        values = {f: float(chosen[f]) for f in unset}
        reasons = dict(
            forgetting="measurement noise: the estimator rule's forgetting, the "
            "memory of the settled window (the prediction-error least squares')",
            filter_time_constant="measurement noise: the estimator rule's filter "
            "time constant, 1/omega_rms of the reference",
        )
        if c.regressor != "filtered":
            reasons["filter_time_constant"] = "not read (acceleration regressor)"
        for f in unset:
            auto[f"controller.{f}"] = dict(value=values[f], reason=reasons[f])
    return dataclasses.replace(
        config, controller=dataclasses.replace(c, **values)
    ), auto


def composite_auto_settings(config) -> dict:
    """The auto_settings of :func:`resolve_composite_settings`."""
    return resolve_composite_settings(config)[1]
