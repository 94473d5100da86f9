"""A benchmark cell as a dynamic experiment's config, and the estimator settings
the dynamic experiment's rule chooses for it.

A cell declares what the dynamic experiment declares (robot, ``sensors:``,
``friction:``, ``armature:``, the regressor, the duration and the periods), so
its settings come from the same rule, called through its public entry point
:func:`drakeft.experiments.dynamic.auto.resolve_auto_settings` (never copied):

- the FT estimator's forgetting and initial information, when its grid entry
  leaves them out;
- the filter time constant of the filtered regressor, for any estimator whose
  grid entry leaves ``filter_time_constant`` out.

Every other estimator field keeps its documented default
(drakeft.online.registry). A field the grid sets is never changed.
"""

from __future__ import annotations

import dataclasses

from drakeft.experiments.dynamic.auto import resolve_auto_settings
from drakeft.experiments.dynamic.config import (
    DynamicExperimentConfig,
    DynamicFiniteTime,
    FrictionConfig,
)
from drakeft.systems.sensors import SensorsConfig

__all__ = ["ChosenSettings", "choose_settings", "dynamic_config", "expand_joints"]

#: The rule's fields that the FT estimator's grid entry may leave out.
FT_FIELDS = ("forgetting", "initial_information")


def expand_joints(value, n: int) -> list[float]:
    """One number for every joint, or a list of n numbers, as a list of n."""
    if isinstance(value, list | tuple):
        return [float(x) for x in value]
    return [float(value)] * n


def dynamic_config(
    robot,
    settings,
    *,
    num_joints: int,
    duration: float,
    time_step: float,
    sensor_step: float,
    excitation_file: str = "",
    seed: int = 0,
    estimator: DynamicFiniteTime | None = None,
) -> DynamicExperimentConfig:
    """The dynamic experiment's config that declares what the cell declares.

    Args:
        robot: a registered name or a drakeft.robots.RobotConfig.
        settings: the cell's drakeft.campaigns.config.SensorSettings.
        num_joints: the robot's moving joints (for one-number friction).
        duration: simulated s. time_step: the estimator's period (s).
        sensor_step: the sensors' period and the plant's step (s).
        seed: the sensors' seed (the cell's).
        estimator: the FT estimator's fields (default: all left to the rule).
    """
    n = num_joints
    f = settings.friction
    friction = FrictionConfig(
        viscous=expand_joints(f["viscous"], n) if "viscous" in f else [],
        coulomb=expand_joints(f["coulomb"], n) if "coulomb" in f else [],
        coulomb_velocity=float(f.get("coulomb_velocity", 0.05)),
    )
    armature = expand_joints(settings.armature, n) if settings.armature else []
    sensors = SensorsConfig(
        **settings.sensors, torque_noise_sigma=settings.torque_noise_sigma, seed=seed
    )
    est = estimator if estimator is not None else DynamicFiniteTime()
    est = dataclasses.replace(est, time_step=time_step, regressor=settings.regressor)
    return DynamicExperimentConfig(
        robot=robot,
        estimator=est,
        duration=duration,
        time_step=sensor_step,
        excitation_file=excitation_file,
        friction=friction,
        armature=armature,
        sensors=sensors,
    )


@dataclasses.dataclass(frozen=True)
class ChosenSettings:
    """An estimator entry completed for one (robot, sensor entry).

    Attributes:
        spec: the estimator's gains for drakeft.online.registry (the FT
            estimator's forgetting and initial information filled in).
        filter_time_constant: l of the filtered regressor (s), or None on the
            acceleration regressor.
        record: {field: {"value", "source"}} with source "grid" (set in the
            grid), "rule" (the rule's choice, with its reason) or "default"
            (the dynamic experiment's default where the rule chooses nothing).
    """

    spec: dict
    filter_time_constant: float | None
    record: dict


def choose_settings(spec: dict, config: DynamicExperimentConfig) -> ChosenSettings:
    """The settings of estimator entry ``spec`` ({kind, gains...,
    filter_time_constant?}) in the cell declared by ``config``
    (:func:`dynamic_config`).

    Raises:
        drakeft.validation.FieldError: a sensor set the rule cannot serve (its
            one-line message names the field).
    """
    spec = dict(spec)
    kind = spec.get("kind")
    filtered = config.estimator.regressor == "filtered"
    given_l = spec.pop("filter_time_constant", None)
    fields = {}
    if kind == "ft":
        fields = {k: spec.get(k) for k in FT_FIELDS}
    if filtered:
        fields["filter_time_constant"] = given_l
    # The campaign's estimators accumulate from t = 0 (no start_time).
    estimator = dataclasses.replace(config.estimator, start_time=0.0, **fields)
    resolved, auto = resolve_auto_settings(
        dataclasses.replace(config, estimator=estimator)
    )
    record = {}
    for name, given in fields.items():
        value = getattr(resolved.estimator, name)
        if given is not None:
            record[name] = {"value": float(given), "source": "grid"}
        elif f"estimator.{name}" in auto:
            reason = auto[f"estimator.{name}"]["reason"]
            record[name] = {"value": float(value), "source": "rule", "reason": reason}
        else:
            record[name] = {
                "value": float(value),
                "source": "default",
                "reason": "ideal world: the paper's value",
            }
        if name in FT_FIELDS:
            spec[name] = float(value)
    l_f = (
        float(resolved.estimator.filter_time_constant)
        if filtered and resolved.estimator.filter_time_constant is not None
        else None
    )
    return ChosenSettings(spec=spec, filter_time_constant=l_f, record=record)


def settings_text(record: dict) -> str:
    """``field=value (source)`` entries of a record, ``; ``-separated (the
    results.csv column)."""
    return "; ".join(
        f"{name}={item['value']:.6g} ({item['source']})"
        for name, item in sorted(record.items())
    )
