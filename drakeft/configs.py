"""Typed experiment configs: the YAML files under diagrams/ and the user's own.

A config file is a YAML mapping loaded with ``pydrake.common.yaml.yaml_load_typed``
into one of the experiment dataclasses (every field has a documented default):

- ``kinematic``: :class:`drakeft.experiments.kinematic.KinematicExperimentConfig`
  (diagrams/kinematic_estimation.yaml holds the paper's Section V-A setup);
- ``dynamic``: :class:`drakeft.experiments.dynamic.DynamicExperimentConfig`
  (diagrams/dynamic_estimation.yaml holds the paper's Section V-B setup);
- ``payload``: :class:`drakeft.payload.config.PayloadExperimentConfig`
  (diagrams/payload_panda.yaml, diagrams/payload_baxter.yaml): chosen by
  ``experiment: payload`` only (:data:`NAMED_EXPERIMENTS`), never from its
  fields, and not one of the paper's.

Which one a file is: its optional top-level key ``experiment: kinematic`` (or
``dynamic``), else the fields it sets (``estimator`` and ``noise_sigma`` only
exist in the kinematic one, ``controller`` and ``K1`` only in the dynamic one;
``estimator`` alone means kinematic, as in the first layout).
Fields left out take the dataclass default.

Both take ``robot:`` as a registered name (``robot: panda``), a URDF or
RobotConfig YAML file (relative to the config file, not to the working folder;
the ``urdf:`` inside a RobotConfig YAML is relative to that YAML file), or a
mapping with the fields of RobotConfig (its ``urdf:`` relative to the config
file). The dynamic ``controller:`` and ``estimator:`` are
tagged unions (``controller: !Pid {kp: [...]}``); the first layout's strings
(``controller: pid``) and flat gain fields (``pid_kp``, ``slotine_li_gain``,
``forgetting``, ...) are rewritten into them before typed loading
(:func:`normalize_dynamic`), after checking each under its own name; see
drakeft.experiments.dynamic.config. The kinematic ``estimator:`` is a tagged
union too (``estimator: !KinematicFiniteTime {gain: 0.025}``); its strings
(``estimator: ft``) and flat fields (``gain``, ``gradient_gain``, ...) stay
valid (drakeft.experiments.kinematic.estimators).

The reading, checking and typed loading are drakeft.experiments.loader's and
drakeft.schema's; this module knows the experiments and dispatches.

Numbers follow YAML 1.2: ``1e-6`` is a float (YAML 1.1, which PyYAML and
pydrake's ``yaml_load`` read, makes it a string). A key given twice is an error.

Errors are :class:`ConfigError` (a ValueError; drakeft.schema's one config
error type) with one line naming the file, the field and what was expected;
values longer than 80 characters are cut. Every
field is checked (types here, values by the experiment's ``validate``) before
anything is built or simulated.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from drakeft.experiments.dynamic.config import (
    FLAT_FIELDS,
    DynamicExperimentConfig,
    normalize_dynamic,
)
from drakeft.experiments.dynamic.config import validate as validate_dynamic
from drakeft.experiments.kinematic.config import (
    KinematicExperimentConfig,
    normalize_kinematic,
)
from drakeft.experiments.kinematic.config import validate as validate_kinematic
from drakeft.experiments.loader import load_mapping, read_mapping, robot_shorthand
from drakeft.payload.config import PayloadExperimentConfig
from drakeft.payload.config import validate as validate_payload
from drakeft.resources import diagrams_dir
from drakeft.schema import (
    ConfigError,
    DuplicateKeyError,
    check_type,
    read_yaml,
    short_repr,
)

__all__ = [
    "EXPERIMENTS",
    "NAMED_EXPERIMENTS",
    "NORMALIZERS",
    "PAPER_CONFIGS",
    "VALIDATORS",
    "ConfigError",
    "DuplicateKeyError",
    "check_type",
    "detect_experiment",
    "load_config",
    "load_paper_config",
    "normalize_dynamic",
    "normalize_kinematic",
    "read_yaml",
    "robot_shorthand",
]

#: Experiment name -> config schema.
EXPERIMENTS: dict[str, type] = {
    "kinematic": KinematicExperimentConfig,
    "dynamic": DynamicExperimentConfig,
}

#: Experiments chosen by ``experiment: NAME`` only (not detected from the
#: fields, no paper config).
NAMED_EXPERIMENTS: dict[str, type] = {"payload": PayloadExperimentConfig}

_DIAGRAMS = diagrams_dir()
#: The paper's experiments, as shipped under diagrams/.
PAPER_CONFIGS: dict[str, Path] = {
    "kinematic": _DIAGRAMS / "kinematic_estimation.yaml",
    "dynamic": _DIAGRAMS / "dynamic_estimation.yaml",
}

#: Experiment name -> its complete validator (raises FieldError).
VALIDATORS = {
    "kinematic": validate_kinematic,
    "dynamic": validate_dynamic,
    "payload": validate_payload,
}
#: Experiment name -> the rewrite of its first-layout spellings (raw YAML).
NORMALIZERS = {
    "kinematic": normalize_kinematic,
    "dynamic": normalize_dynamic,
    "payload": robot_shorthand,
}


def detect_experiment(raw: dict, filename) -> str:
    """The experiment a raw YAML mapping configures (see the module docstring)."""
    if "experiment" in raw:
        name = raw["experiment"]
        if name not in EXPERIMENTS and name not in NAMED_EXPERIMENTS:
            raise ConfigError(
                filename,
                "experiment",
                f"expected one of {[*EXPERIMENTS, *NAMED_EXPERIMENTS]}, got "
                f"{short_repr(name)}",
            )
        return name
    fields = {
        k: {f.name for f in dataclasses.fields(s)} for k, s in EXPERIMENTS.items()
    }
    fields["dynamic"] |= set(FLAT_FIELDS)
    only = {
        k: v - set().union(*(w for j, w in fields.items() if j != k))
        for k, v in fields.items()
    }
    hits = [k for k in EXPERIMENTS if only[k] & set(raw)]
    if len(hits) == 1:
        return hits[0]
    if not hits and "estimator" in raw:
        # The first layout's rule: only the kinematic experiment had `estimator`.
        return "kinematic"
    raise ConfigError(
        filename,
        "experiment",
        "cannot tell which experiment this is; add 'experiment: kinematic' or "
        "'experiment: dynamic'",
    )


def load_config(filename: str | Path, experiment: str | None = None, **overrides):
    """Loads, type-checks and validates a config file.

    Args:
        filename: the YAML file.
        experiment: "kinematic" or "dynamic"; detected from the file if None.
        overrides: field values applied after loading (e.g. duration=2.0).

    Returns:
        (experiment name, config dataclass instance).

    Raises:
        ConfigError: missing file, bad YAML, unknown key, wrong type, or a value
            the experiment rejects (e.g. a negative gain).
    """
    path = Path(filename)
    raw = read_mapping(path)
    name = experiment or detect_experiment(raw, path)
    schema = EXPERIMENTS.get(name) or NAMED_EXPERIMENTS[name]
    config = load_mapping(
        raw, path, schema, VALIDATORS[name], NORMALIZERS[name], **overrides
    )
    return name, config


def load_paper_config(experiment: str, **overrides):
    """The paper's config for an experiment: diagrams/<...>.yaml if present (it is
    in a source checkout), else the dataclass defaults, which equal it."""
    path = PAPER_CONFIGS[experiment]
    if path.is_file():
        return load_config(path, experiment, **overrides)[1]
    config = EXPERIMENTS[experiment]()
    return dataclasses.replace(config, **overrides) if overrides else config
