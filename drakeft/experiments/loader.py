"""The one loader of the experiment config files (drakeft.configs dispatches).

A file is read by :func:`drakeft.schema.read_yaml` (YAML 1.2 numbers, no
duplicated keys), its first-layout spellings rewritten by the experiment's
``normalize`` (the robot shorthand at least: :func:`robot_shorthand`),
type-checked against the schema (:func:`drakeft.schema.check_type`), loaded
with ``pydrake.common.yaml.yaml_load_typed``, given its overrides and checked
by the experiment's ``validate``. Every error is a one-line
:class:`drakeft.schema.ConfigError` naming the file and the field.

Layer: builders (experiments); imports robots and the schema only.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path

from pydrake.common.yaml import yaml_dump, yaml_load_typed

from drakeft.robots import RobotError, robot_config
from drakeft.schema import ConfigError, FieldError, check_type, read_yaml, short_repr

__all__ = ["load_mapping", "read_mapping", "robot_shorthand"]


def robot_shorthand(raw: dict, filename) -> dict:
    """``robot: NAME`` -> ``robot: {name: NAME}``; ``robot: FILE.urdf`` or
    ``robot: FILE.yaml`` (a RobotConfig file; relative to this YAML file) -> its
    fields; a mapping without ``name`` gets ``name: ""`` (else it would merge
    into the default robot, baxter)."""
    robot = raw.get("robot")
    if isinstance(robot, str) and robot.endswith((".urdf", ".yaml", ".yml")):
        try:
            config = robot_config(robot, Path(filename).parent.resolve())
        except RobotError as e:
            raise ConfigError(filename, "robot", str(e).splitlines()[0]) from e
        raw = dict(raw, robot=dataclasses.asdict(config))
    elif isinstance(robot, str):
        raw = dict(raw, robot={"name": robot})
    elif isinstance(robot, dict):
        robot = dict(robot)
        if "name" not in robot:
            robot["name"] = ""
        urdf = robot.get("urdf")
        if isinstance(urdf, str) and urdf and not Path(urdf).is_absolute():
            # A URDF path is relative to the YAML file that names it.
            robot["urdf"] = str((Path(filename).parent / urdf).resolve())
        raw = dict(raw, robot=robot)
    return raw


def read_mapping(filename: str | Path) -> dict:
    """The raw YAML mapping of a config file ({} for an empty file).

    Raises:
        ConfigError: missing file, a directory, bad YAML, or not a mapping.
    """
    path = Path(filename)
    if path.is_dir():
        raise ConfigError(path, None, "is a directory, expected a YAML config file")
    if not path.is_file():
        raise ConfigError(path, None, "no such config file")
    raw = read_yaml(path)
    if raw is None:
        raw = {}
    if not isinstance(raw, dict):
        raise ConfigError(
            path, None, f"expected a mapping of fields, got {short_repr(raw)}"
        )
    return raw


def load_mapping(
    raw: dict,
    filename: str | Path,
    schema: type,
    validate: Callable,
    normalize: Callable | None = None,
    **overrides,
):
    """The config dataclass ``schema`` of a raw YAML mapping read from
    ``filename`` (:func:`read_mapping`), normalized (``normalize(raw,
    filename)``, default :func:`robot_shorthand`), type-checked, loaded, given
    ``overrides`` (field values) and validated (``validate(config)``).

    ``normalize`` returns the rewritten mapping, or (mapping, {stored field:
    the field as the file wrote it}) when it moved fields (a tagged kinematic
    estimator's ``estimator.gain`` is stored as ``gain``): an error of a moved
    field names it as written.

    Raises:
        ConfigError: unknown key, wrong type, or a value ``validate`` rejects.
    """
    path = Path(filename)
    raw = {k: v for k, v in raw.items() if k != "experiment"}
    raw = (normalize or robot_shorthand)(raw, path)
    raw, written = raw if isinstance(raw, tuple) else (raw, {})
    check_type(raw, schema, "", path)
    try:
        config = yaml_load_typed(schema=schema, data=yaml_dump(raw), defaults=schema())
    except Exception as e:  # noqa: BLE001 - anything left is a type problem
        raise ConfigError(path, None, str(e).splitlines()[0]) from e
    if config.robot.urdf and not Path(config.robot.urdf).is_absolute():
        # A URDF path is relative to the YAML file that names it.
        urdf = str((path.parent / config.robot.urdf).resolve())
        config.robot = dataclasses.replace(config.robot, urdf=urdf)
    excitation = getattr(config, "excitation_file", "")
    if excitation and not Path(excitation).is_absolute():
        # Next to the config file if it is there, else in the source tree (the
        # first layout's rule, which the shipped configs use).
        beside = path.parent / excitation
        if beside.is_file():
            config.excitation_file = str(beside.resolve())
    if overrides:
        config = dataclasses.replace(config, **overrides)
    try:
        validate(config)
    except FieldError as e:
        raise ConfigError(path, _as_written(e.field, written), e.message) from e
    except RobotError as e:
        raise ConfigError(path, "robot", str(e).splitlines()[0]) from e
    return config


def _as_written(field: str, written: dict) -> str:
    """``field`` (``gain``, ``initial_estimate[2]``) as the file wrote it."""
    for stored, name in written.items():
        if field == stored or field.startswith(stored + "["):
            return name + field[len(stored) :]
    return field
