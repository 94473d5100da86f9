"""The first layout's spellings of the dynamic experiment, rewritten into the
tagged form (drakeft.experiments.dynamic.config's module docstring lists them):

- controller and estimator strings (:data:`CONTROLLER_SHORTHANDS`,
  :data:`ESTIMATOR_SHORTHANDS`), in YAML and in Python
  (``DynamicExperimentConfig(controller="pid")``);
- the flat gain fields (:data:`FLAT_FIELDS`), checked under their own names
  (:func:`check_flat_fields`) before :func:`normalize_dynamic` moves them
  into the config they belong to.

Layer: builders.
"""

import dataclasses

from drakeft import schema as v
from drakeft.experiments.dynamic.controllers import (
    LEAKAGES,
    ROBUST_TERMS,
    AdaptiveFiniteTime,
    Composite,
    Na2015,
    NaturalAdaptive,
    Pid,
    SlotineLi,
)
from drakeft.experiments.dynamic.estimators import (
    PAPER_ESTIMATOR,
    DynamicFiniteTime,
    NoEstimator,
)
from drakeft.experiments.dynamic.prior import resolve_prior_path
from drakeft.experiments.loader import robot_shorthand
from drakeft.robots import RobotConfig, RobotError, load_robot
from drakeft.schema import ConfigError, FieldError

__all__ = [
    "CONTROLLERS",
    "CONTROLLER_SHORTHANDS",
    "ESTIMATOR_SHORTHANDS",
    "FLAT_FIELDS",
    "apply_controller_shorthand",
    "check_flat_fields",
    "controller_kind",
    "estimator_from_shorthand",
    "normalize_dynamic",
]

#: Tag-less names of the first layout -> (controller config, estimator or
#: "default" (the field's default), model_reduction).
CONTROLLER_SHORTHANDS = {
    "ft": (AdaptiveFiniteTime, "default", True),
    "ft_full": (AdaptiveFiniteTime, "default", False),
    "slotine_li": (SlotineLi, None, True),
    "na2015": (Na2015, "default", True),
    "pid": (Pid, None, True),
    "composite": (Composite, None, True),
}
#: The controllers the experiment can run, as shorthands.
CONTROLLERS = tuple(CONTROLLER_SHORTHANDS)
#: Estimator shorthands -> estimator config class (None: no estimator).
ESTIMATOR_SHORTHANDS = {"ft": DynamicFiniteTime, "none": NoEstimator}

#: Flat fields of the first layout -> (which config, its field). "controller:X"
#: applies when the controller is X; "estimator" to the estimator.
FLAT_FIELDS = {
    "K2": ("controller:AdaptiveFiniteTime", "K2"),
    "adaptation_gain": ("controller:AdaptiveFiniteTime", "adaptation_gain"),
    "robust_term": ("controller:AdaptiveFiniteTime", "robust_term"),
    "boundary_layer": ("controller:AdaptiveFiniteTime", "boundary_layer"),
    "leakage": ("controller:AdaptiveFiniteTime", "leakage"),
    "slotine_li_gain": ("controller:SlotineLi", "adaptation_gain"),
    "na2015_gain": ("controller:Na2015", "adaptation_gain"),
    "na2015_error_gain": ("controller:Na2015", "error_gain"),
    "pid_kp": ("controller:Pid", "kp"),
    "pid_ki": ("controller:Pid", "ki"),
    "pid_kd": ("controller:Pid", "kd"),
    "forgetting": ("estimator", "forgetting"),
    "initial_information": ("estimator", "initial_information"),
    "estimator_time_step": ("estimator", "time_step"),
}


_KINDS = {
    AdaptiveFiniteTime: "ft",
    SlotineLi: "slotine_li",
    Na2015: "na2015",
    Pid: "pid",
    Composite: "composite",
    NaturalAdaptive: "natural",
}


def apply_controller_shorthand(config, name: str) -> None:
    """Sets ``config.controller`` (and model_reduction, and the estimator if it is
    the default) from a first-layout controller string."""
    if name not in CONTROLLER_SHORTHANDS:
        raise ConfigError(
            None, None, f"controller must be one of {CONTROLLERS}, got {name!r}"
        )
    cls, estimator, reduction = CONTROLLER_SHORTHANDS[name]
    config.controller = cls()
    config.model_reduction = reduction and config.model_reduction
    if estimator is None and _is_default_estimator(config.estimator):
        config.estimator = NoEstimator()


def _is_default_estimator(e) -> bool:
    """``e`` is DynamicFiniteTime() with its unset fields, or with the
    paper's values in them (what they resolve to in the ideal world)."""
    paper = PAPER_ESTIMATOR
    if not isinstance(e, DynamicFiniteTime):
        return False
    fill = {k: x for k, x in paper.items() if getattr(e, k) is None}
    return dataclasses.replace(e, **fill) == dataclasses.replace(
        DynamicFiniteTime(), **paper
    )


def estimator_from_shorthand(name: str):
    """The estimator config of a shorthand string ("ft", "none")."""
    if name not in ESTIMATOR_SHORTHANDS:
        raise ConfigError(
            None,
            None,
            f"estimator must be one of {tuple(ESTIMATOR_SHORTHANDS)}, got {name!r}",
        )
    return ESTIMATOR_SHORTHANDS[name]()


def controller_kind(config) -> str:
    """The run's first-layout name: "ft", "ft_full", "slotine_li", "na2015", "pid"."""
    kind = _KINDS[type(config.controller)]
    return "ft_full" if kind == "ft" and not config.model_reduction else kind


def check_flat_fields(raw: dict, num_joints: int) -> None:
    """Checks the first layout's flat fields of a raw YAML mapping under their own
    names (K1 first, then FLAT_FIELDS' order), whether or not the chosen
    controller uses them; raises drakeft.validation.FieldError."""
    n = num_joints
    if "K1" in raw:
        v.gains("K1", raw["K1"], n, strict=True)
    checks = {
        "K2": lambda x: v.gains("K2", x, n, strict=False),
        "adaptation_gain": lambda x: v.positive("adaptation_gain", x),
        "robust_term": lambda x: v.choice("robust_term", x, ROBUST_TERMS),
        "boundary_layer": lambda x: v.positive("boundary_layer", x),
        "leakage": lambda x: v.choice("leakage", x, LEAKAGES),
        "slotine_li_gain": lambda x: v.positive("slotine_li_gain", x),
        "na2015_gain": lambda x: v.positive("na2015_gain", x),
        "na2015_error_gain": lambda x: v.positive("na2015_error_gain", x),
        "pid_kp": lambda x: v.gains("pid_kp", x, n, strict=True),
        "pid_ki": lambda x: v.gains("pid_ki", x, n, strict=False),
        "pid_kd": lambda x: v.gains("pid_kd", x, n, strict=True),
        "forgetting": lambda x: v.positive("forgetting", x),
        "initial_information": lambda x: v.positive("initial_information", x),
        "estimator_time_step": lambda x: v.positive("estimator_time_step", x),
    }
    for key in FLAT_FIELDS:
        if key in raw:
            checks[key](raw[key])


def normalize_dynamic(raw: dict, filename) -> dict:
    """Rewrites the first layout's dynamic YAML into the tagged form.

    - ``controller: ft|ft_full|slotine_li|na2015|pid`` -> the tagged config
      (``ft_full`` also sets ``model_reduction: false``; ``slotine_li`` and
      ``pid`` mean no estimator unless ``estimator`` is given);
    - ``estimator: ft|none`` -> ``!DynamicFiniteTime {}`` or null;
    - flat gain fields (drakeft.experiments.dynamic.config.FLAT_FIELDS) go
      into the config they belong to; those of another controller than the
      chosen one are ignored, as they were. With a tagged controller or
      estimator they are an error that says where to write them.
    """
    raw = robot_shorthand(raw, filename)
    if "prior" in raw:
        raw = dict(raw, prior=resolve_prior_path(raw["prior"], filename))
    robot = raw.get("robot", {"name": "baxter"})
    try:
        model = load_robot(RobotConfig(**robot)) if isinstance(robot, dict) else None
    except RobotError as e:
        raise ConfigError(filename, "robot", str(e).splitlines()[0]) from e
    except TypeError:
        model = None  # unknown robot keys: _check names them
    try:
        if model is not None:
            check_flat_fields(raw, model.num_joints)
    except FieldError as e:
        raise ConfigError(filename, e.field, e.message) from e
    flat = {k: raw[k] for k in FLAT_FIELDS if k in raw}
    raw = {k: v for k, v in raw.items() if k not in FLAT_FIELDS}
    controller = raw.get("controller", "ft")
    estimator_given = "estimator" in raw
    estimator = raw.get("estimator", "ft")
    if isinstance(estimator, str):
        if estimator not in ESTIMATOR_SHORTHANDS:
            raise ConfigError(
                filename,
                "estimator",
                f"expected one of {list(ESTIMATOR_SHORTHANDS)} or a tagged "
                f"estimator (estimator: !DynamicFiniteTime {{...}}), got {estimator!r}",
            )
        cls = ESTIMATOR_SHORTHANDS[estimator]
        estimator = {"_tag": f"!{cls.__name__}"}
    elif flat and any(v[0] == "estimator" for k, v in FLAT_FIELDS.items() if k in flat):
        key = next(k for k in flat if FLAT_FIELDS[k][0] == "estimator")
        raise ConfigError(
            filename,
            key,
            f"with a tagged estimator, write it inside: estimator: "
            f"{{{FLAT_FIELDS[key][1]}: ...}}",
        )
    if isinstance(controller, str):
        if controller not in CONTROLLER_SHORTHANDS:
            raise ConfigError(
                filename,
                "controller",
                f"expected one of {list(CONTROLLERS)} or a tagged "
                f"controller (controller: !Pid {{...}}), got {controller!r}",
            )
        cls, default_estimator, reduction = CONTROLLER_SHORTHANDS[controller]
        controller = {"_tag": f"!{cls.__name__}"}
        if not reduction:
            raw["model_reduction"] = False
        if default_estimator is None and not estimator_given:
            estimator = {"_tag": "!NoEstimator"}
        for key, (target, name) in FLAT_FIELDS.items():
            if key not in flat:
                continue
            if target == f"controller:{cls.__name__}":
                controller[name] = flat[key]
            elif (
                target == "estimator" and estimator.get("_tag") == "!DynamicFiniteTime"
            ):
                estimator[name] = flat[key]
    elif flat:
        key = next(iter(flat))
        target, name = FLAT_FIELDS[key]
        where = (
            "estimator"
            if target == "estimator"
            else f"controller: !{target.split(':')[1]}"
        )
        raise ConfigError(
            filename,
            key,
            f"a field of the first layout; with a tagged controller write it "
            f"inside {where} {{{name}: ...}}",
        )
    raw["controller"] = controller
    raw["estimator"] = estimator
    return raw
