"""Typed experiment configs: the YAML files under diagrams/ and the user's own.

A config file is a YAML mapping loaded with ``pydrake.common.yaml.yaml_load_typed``
into one of the experiment dataclasses (every field has a documented default):

- ``kinematic``: :class:`drakeft.experiments.kinematic.KinematicExperimentConfig`
  (diagrams/kinematic_estimation.yaml holds the paper's Section V-A setup);
- ``dynamic``: :class:`drakeft.experiments.dynamic.DynamicExperimentConfig`
  (diagrams/dynamic_estimation.yaml holds the paper's Section V-B setup).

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
drakeft.experiments.dynamic.config.

Numbers follow YAML 1.2: ``1e-6`` is a float (YAML 1.1, which PyYAML and
pydrake's ``yaml_load`` read, makes it a string). A key given twice is an error.

Errors are :class:`ConfigError` (a ValueError) with one line naming the file, the
field and what was expected; values longer than 80 characters are cut. Every
field is checked (types here, values by the experiment's ``validate``) before
anything is built or simulated.
"""

from __future__ import annotations

import dataclasses
import re
import types
import typing
from pathlib import Path

import yaml  # PyYAML, a dependency of drake (its yaml_load uses it too)
from pydrake.common.yaml import yaml_dump, yaml_load_typed

from drakeft.experiments.dynamic import config as _dynamic
from drakeft.experiments.dynamic.config import DynamicExperimentConfig
from drakeft.experiments.kinematic import config as _kinematic
from drakeft.experiments.kinematic.config import KinematicExperimentConfig
from drakeft.robots import (
    RobotConfig,
    RobotError,
    load_robot,
    robot_config,
    yaml_error_line,
)
from drakeft.validation import FieldError, short_repr

#: Experiment name -> config schema.
EXPERIMENTS: dict[str, type] = {
    "kinematic": KinematicExperimentConfig,
    "dynamic": DynamicExperimentConfig,
}

_DIAGRAMS = _dynamic.repo_root() / "diagrams"  # = drakeft.resources.diagrams_dir()
#: The paper's experiments, as shipped under diagrams/.
PAPER_CONFIGS: dict[str, Path] = {
    "kinematic": _DIAGRAMS / "kinematic_estimation.yaml",
    "dynamic": _DIAGRAMS / "dynamic_estimation.yaml",
}


class ConfigError(ValueError):
    """A bad config: ``str(error)`` is one line, file: field: what was expected."""

    def __init__(self, filename, field: str | None, message: str):
        self.filename = str(filename)
        self.field = field
        where = f"{self.filename}: {field}" if field else self.filename
        super().__init__(f"{where}: {message}")


def _type_name(tp) -> str:
    return getattr(tp, "__name__", str(tp))


def _check(value, tp, path: str, filename) -> None:
    """Checks a raw YAML value against a dataclass field type, recursively."""
    origin = typing.get_origin(tp)
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise ConfigError(
                filename, path, f"expected a mapping, got {short_repr(value)}"
            )
        hints = typing.get_type_hints(tp)
        hints = {f.name: hints[f.name] for f in dataclasses.fields(tp)}
        for key, sub in value.items():
            if key not in hints:
                known = ", ".join(hints)
                raise ConfigError(
                    filename,
                    f"{path}.{key}" if path else key,
                    f"unknown key (known keys: {known})",
                )
            _check(sub, hints[key], f"{path}.{key}" if path else key, filename)
        return
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(tp)
        if value is None and type(None) in args:
            return
        classes = [a for a in args if dataclasses.is_dataclass(a)]
        if classes and isinstance(value, dict):
            # A tagged union (pydrake yaml: "!Name" tag; untagged = the first).
            tag = value.get("_tag")
            if tag is None:
                chosen = classes[0]
            else:
                by_name = {f"!{c.__name__}": c for c in classes}
                if tag not in by_name:
                    names = ", ".join(by_name)
                    raise ConfigError(
                        filename, path, f"unknown tag {tag} (known tags: {names})"
                    )
                chosen = by_name[tag]
            _check(
                {k: v for k, v in value.items() if k != "_tag"}, chosen, path, filename
            )
            return
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                _check(value, arg, path, filename)
                return
            except ConfigError as e:
                errors.append(e)
        raise errors[0]
    if origin is list:
        (item,) = typing.get_args(tp) or (typing.Any,)
        if not isinstance(value, list):
            raise ConfigError(
                filename,
                path,
                f"expected a list of {_type_name(item)}, got {short_repr(value)}",
            )
        for i, sub in enumerate(value):
            _check(sub, item, f"{path}[{i}]", filename)
        return
    if origin is dict:
        key_type, item = typing.get_args(tp) or (str, typing.Any)
        if not isinstance(value, dict):
            raise ConfigError(filename, path, f"expected a mapping, got {value!r}")
        for key, sub in value.items():
            _check(key, key_type, f"{path}", filename)
            _check(sub, item, f"{path}.{key}", filename)
        return
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(
                filename, path, f"expected a number, got {short_repr(value)}"
            )
        return
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(
                filename, path, f"expected an integer, got {short_repr(value)}"
            )
        return
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(
                filename, path, f"expected true or false, got {short_repr(value)}"
            )
        return
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(
                filename, path, f"expected a string, got {short_repr(value)}"
            )
        return


#: Experiment name -> its complete validator (raises FieldError).
VALIDATORS = {
    "kinematic": _kinematic.validate,
    "dynamic": _dynamic.validate,
}


class _Loader(yaml.SafeLoader):
    """PyYAML's safe loader with YAML 1.2 floats and no duplicated keys."""


# YAML 1.2 core schema floats: 1e-6, 1E+3, .5, 5., -.inf, .nan (YAML 1.1 wants a
# dot in the mantissa and a sign in the exponent).
_FLOAT = re.compile(
    r"""^(?:[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?
    |[-+]?\.(?:inf|Inf|INF)
    |\.(?:nan|NaN|NAN))$""",
    re.X,
)
_Loader.yaml_implicit_resolvers = {
    k: [(tag, regexp) for tag, regexp in v if tag != "tag:yaml.org,2002:float"]
    for k, v in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
_Loader.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT, list("-+0123456789."))


class DuplicateKeyError(yaml.YAMLError):
    def __init__(self, key, mark):
        self.key, self.mark = key, mark
        super().__init__(f"key {key!r} is given twice (line {mark.line + 1})")


def _construct_mapping(loader, node, deep=False):
    loader.flatten_mapping(node)
    seen = set()
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=True)
        if key in seen:
            raise DuplicateKeyError(key, key_node.start_mark)
        seen.add(key)
    return yaml.SafeLoader.construct_mapping(loader, node, deep)


_Loader.add_constructor(
    yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping
)


def _construct_tagged(loader, suffix, node):
    # A tagged mapping (``controller: !Pid {kp: [...]}``) as pydrake's yaml_load
    # reads it: the mapping plus "_tag"; yaml_dump writes it back as the tag.
    if not isinstance(node, yaml.MappingNode):
        raise yaml.constructor.ConstructorError(
            None, None, f"expected a mapping after the tag !{suffix}", node.start_mark
        )
    return {**_construct_mapping(loader, node, deep=True), "_tag": f"!{suffix}"}


_Loader.add_multi_constructor("!", _construct_tagged)


def read_yaml(path: str | Path):
    """The raw content of a YAML file: YAML 1.2 floats, duplicated keys rejected.

    Raises:
        ConfigError: not valid YAML, or a key given twice.
    """
    try:
        with open(path, encoding="utf-8") as f:
            return yaml.load(f, Loader=_Loader)  # noqa: S506 - a SafeLoader
    except DuplicateKeyError as e:
        raise ConfigError(
            path, str(e.key), f"given twice (line {e.mark.line + 1})"
        ) from None
    except yaml.YAMLError as e:
        text = yaml_error_line(e)
        raise ConfigError(path, None, f"not valid YAML at {text[:160]}") from None
    except UnicodeDecodeError as e:
        raise ConfigError(path, None, f"not a text file ({e.reason})") from None
    except OSError as e:
        raise ConfigError(path, None, f"cannot read it ({e.strerror})") from None


def _robot_shorthand(raw: dict, filename) -> dict:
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
    raw = _robot_shorthand(raw, filename)
    robot = raw.get("robot", {"name": "baxter"})
    try:
        model = load_robot(RobotConfig(**robot)) if isinstance(robot, dict) else None
    except RobotError as e:
        raise ConfigError(filename, "robot", str(e).splitlines()[0]) from e
    except TypeError:
        model = None  # unknown robot keys: _check names them
    try:
        if model is not None:
            _dynamic.check_flat_fields(raw, model.num_joints)
    except FieldError as e:
        raise ConfigError(filename, e.field, e.message) from e
    flat = {k: raw[k] for k in _dynamic.FLAT_FIELDS if k in raw}
    raw = {k: v for k, v in raw.items() if k not in _dynamic.FLAT_FIELDS}
    controller = raw.get("controller", "ft")
    estimator_given = "estimator" in raw
    estimator = raw.get("estimator", "ft")
    if isinstance(estimator, str):
        if estimator not in _dynamic.ESTIMATOR_SHORTHANDS:
            raise ConfigError(
                filename,
                "estimator",
                f"expected one of {list(_dynamic.ESTIMATOR_SHORTHANDS)} or a tagged "
                f"estimator (estimator: !DynamicFiniteTime {{...}}), got {estimator!r}",
            )
        cls = _dynamic.ESTIMATOR_SHORTHANDS[estimator]
        estimator = {"_tag": f"!{cls.__name__}"}
    elif flat and any(
        v[0] == "estimator" for k, v in _dynamic.FLAT_FIELDS.items() if k in flat
    ):
        key = next(k for k in flat if _dynamic.FLAT_FIELDS[k][0] == "estimator")
        raise ConfigError(
            filename,
            key,
            f"with a tagged estimator, write it inside: estimator: "
            f"{{{_dynamic.FLAT_FIELDS[key][1]}: ...}}",
        )
    if isinstance(controller, str):
        if controller not in _dynamic.CONTROLLER_SHORTHANDS:
            raise ConfigError(
                filename,
                "controller",
                f"expected one of {list(_dynamic.CONTROLLERS)} or a tagged "
                f"controller (controller: !Pid {{...}}), got {controller!r}",
            )
        cls, default_estimator, reduction = _dynamic.CONTROLLER_SHORTHANDS[controller]
        controller = {"_tag": f"!{cls.__name__}"}
        if not reduction:
            raw["model_reduction"] = False
        if default_estimator is None and not estimator_given:
            estimator = {"_tag": "!NoEstimator"}
        for key, (target, name) in _dynamic.FLAT_FIELDS.items():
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
        target, name = _dynamic.FLAT_FIELDS[key]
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


def detect_experiment(raw: dict, filename) -> str:
    """The experiment a raw YAML mapping configures (see the module docstring)."""
    if "experiment" in raw:
        name = raw["experiment"]
        if name not in EXPERIMENTS:
            raise ConfigError(
                filename,
                "experiment",
                f"expected one of {list(EXPERIMENTS)}, got {short_repr(name)}",
            )
        return name
    fields = {
        k: {f.name for f in dataclasses.fields(s)} for k, s in EXPERIMENTS.items()
    }
    fields["dynamic"] |= set(_dynamic.FLAT_FIELDS)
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
    name = experiment or detect_experiment(raw, path)
    schema = EXPERIMENTS[name]
    raw = {k: v for k, v in raw.items() if k != "experiment"}
    if name == "dynamic":
        raw = normalize_dynamic(raw, path)
    else:
        raw = _robot_shorthand(raw, path)
    _check(raw, schema, "", path)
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
        VALIDATORS[name](config)
    except FieldError as e:
        raise ConfigError(path, e.field, e.message) from e
    except RobotError as e:
        raise ConfigError(path, "robot", str(e).splitlines()[0]) from e
    return name, config


def load_paper_config(experiment: str, **overrides):
    """The paper's config for an experiment: diagrams/<...>.yaml if present (it is
    in a source checkout), else the dataclass defaults, which equal it."""
    path = PAPER_CONFIGS[experiment]
    if path.is_file():
        return load_config(path, experiment, **overrides)[1]
    config = EXPERIMENTS[experiment]()
    return dataclasses.replace(config, **overrides) if overrides else config
