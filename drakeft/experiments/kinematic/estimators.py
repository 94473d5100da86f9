"""The kinematic experiment's ``estimator:``, a tagged union like the dynamic one.

Each built-in estimator is its own dataclass with the gains it reads; the YAML
names it with a tag, an untagged mapping is the first one
(KinematicFiniteTime), as in Drake::

    estimator: !KinematicFiniteTime
      gain: 0.025
      forgetting: 0.015
    estimator: !KinematicGradient {gain: 300000.0}

The first layout stays valid as shorthands: the strings (``estimator: ft``,
``gradient``, ``position``, ``rls``, or any name registered with
drakeft.experiments.registry) with the flat gain fields (``gain``,
``gradient_gain``, ``forgetting``, ...). A tagged estimator is stored in that
form: ``KinematicExperimentConfig.estimator`` is the name and each gain is its
flat field (:data:`TAGGED_FIELDS`), which holds the one default: a gain left
out (None) of a tagged estimator is that field's value.

Layer: builders (plain dataclasses).
"""

from __future__ import annotations

import dataclasses

from drakeft.experiments.loader import robot_shorthand
from drakeft.schema import ConfigError, check_type

__all__ = [
    "TAGGED_FIELDS",
    "KinematicEstimatorConfig",
    "KinematicFiniteTime",
    "KinematicGradient",
    "KinematicPosition",
    "KinematicRls",
    "flatten_estimator",
    "normalize_kinematic",
]


@dataclasses.dataclass
class KinematicFiniteTime:
    """Law (12) on the filtered velocity form (``estimator: ft``).

    Attributes:
        gain: Gamma of eq. (12) (m/s); None: the experiment's ``gain``.
        forgetting: vartheta of eq. (10) (1/s); None: ``forgetting``.
        filter_time_constant: l1 of the filters of eq. (9) (s); None:
            ``filter_time_constant``.
        initial_estimate: theta_hat(0) (m); None: ``initial_estimate``.
        discretization: "implicit" or "explicit"; None: ``discretization``.
    """

    gain: float | None = None
    forgetting: float | None = None
    filter_time_constant: float | None = None
    initial_estimate: list[float] | None = None
    discretization: str | None = None


@dataclasses.dataclass
class KinematicGradient:
    """The gradient baseline of Fig. 5 (``estimator: gradient``).

    Attributes:
        gain: Gamma_g (s); None: the experiment's ``gradient_gain``.
        forgetting: vartheta (1/s); None: ``forgetting``.
        filter_time_constant: l1 (s); None: ``filter_time_constant``.
        initial_estimate: theta_hat(0) (m); None: ``initial_estimate``.
    """

    gain: float | None = None
    forgetting: float | None = None
    filter_time_constant: float | None = None
    initial_estimate: list[float] | None = None


@dataclasses.dataclass
class KinematicPosition:
    """Law (12) on the position x = W theta + x0 itself (``estimator: position``).

    Attributes:
        gain: Gamma of eq. (12) (m/s); None: the experiment's ``gain``.
        forgetting: vartheta (1/s); None: ``forgetting``.
        initial_estimate: theta_hat(0) (m); None: ``initial_estimate``.
        discretization: "implicit" or "explicit"; None: ``discretization``.
    """

    gain: float | None = None
    forgetting: float | None = None
    initial_estimate: list[float] | None = None
    discretization: str | None = None


@dataclasses.dataclass
class KinematicRls:
    """Recursive least squares on the position (``estimator: rls``).

    Attributes:
        forgetting: vartheta (1/s); None: the experiment's ``forgetting``.
        initial_estimate: theta_hat(0) (m); None: ``initial_estimate``.
    """

    forgetting: float | None = None
    initial_estimate: list[float] | None = None


KinematicEstimatorConfig = (
    KinematicFiniteTime | KinematicGradient | KinematicPosition | KinematicRls
)

#: Tagged estimator class -> (its registered name, {its field: the
#: experiment's flat field}).
TAGGED_FIELDS: dict[type, tuple[str, dict[str, str]]] = {
    KinematicFiniteTime: (
        "ft",
        {
            "gain": "gain",
            "forgetting": "forgetting",
            "filter_time_constant": "filter_time_constant",
            "initial_estimate": "initial_estimate",
            "discretization": "discretization",
        },
    ),
    KinematicGradient: (
        "gradient",
        {
            "gain": "gradient_gain",
            "forgetting": "forgetting",
            "filter_time_constant": "filter_time_constant",
            "initial_estimate": "initial_estimate",
        },
    ),
    KinematicPosition: (
        "position",
        {
            "gain": "gain",
            "forgetting": "forgetting",
            "initial_estimate": "initial_estimate",
            "discretization": "discretization",
        },
    ),
    KinematicRls: (
        "rls",
        {"forgetting": "forgetting", "initial_estimate": "initial_estimate"},
    ),
}


def flatten_estimator(estimator) -> tuple[str, dict]:
    """(name, {flat field: value}) of a tagged estimator config (the fields
    that are set)."""
    name, fields = TAGGED_FIELDS[type(estimator)]
    values = {
        flat: getattr(estimator, own)
        for own, flat in fields.items()
        if getattr(estimator, own) is not None
    }
    return name, values


def normalize_kinematic(raw: dict, filename) -> tuple[dict, dict]:
    """Rewrites a raw kinematic YAML mapping into the stored form: the robot
    shorthand (drakeft.experiments.loader.robot_shorthand), and a tagged
    ``estimator:`` mapping into its name and flat fields.

    Returns:
        (the mapping, {flat field: ``estimator.FIELD``} of the moved gains),
        as drakeft.experiments.loader.load_mapping takes it.

    Raises:
        ConfigError: an unknown tag or key, a wrong type, or a gain given both
            inside the tagged estimator and as a flat field.
    """
    raw = robot_shorthand(raw, filename)
    estimator = raw.get("estimator")
    if not isinstance(estimator, dict):
        return raw, {}
    check_type(estimator, KinematicEstimatorConfig, "estimator", filename)
    tag = estimator.get("_tag")
    classes = {f"!{c.__name__}": c for c in TAGGED_FIELDS}
    cls = KinematicFiniteTime if tag is None else classes[tag]
    config = cls(**{k: v for k, v in estimator.items() if k != "_tag"})
    name, values = flatten_estimator(config)
    own = {flat: f for f, flat in TAGGED_FIELDS[cls][1].items()}
    for flat in values:
        if flat in raw:
            raise ConfigError(
                filename,
                flat,
                f"given twice: here and inside estimator: !{cls.__name__} "
                f"{{{own[flat]}: ...}}",
            )
    written = {flat: f"estimator.{own[flat]}" for flat in values}
    return {**raw, "estimator": name, **values}, written
