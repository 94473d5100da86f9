"""The one config schema's shared parts: its error type, checks and YAML reader.

Every config of drakeft (the experiment configs, the robot YAML, the benchmark
grid) is read by :func:`read_yaml` (YAML 1.2 numbers, duplicated keys
rejected), checked by the helpers here, and fails with a :class:`ConfigError`:

- :class:`ConfigError` (a ValueError): one line, ``FILE: FIELD: what was
  expected`` (the file and the field when known);
- :class:`FieldError`: the ConfigError of a check that does not know the file
  (``FIELD: expected ..., got ...``); the loader adds the file;
- the checks (:func:`number`, :func:`positive`, :func:`vector`, ...) raise
  FieldError with the found value cut to :data:`MAX_VALUE_CHARS` characters;
- :func:`check_type` checks a raw YAML value against a dataclass field type
  (recursively, tagged unions included) before typed loading.

The CLI prints a ConfigError as ``drakeft: bad config: ...`` and exits with 2.

Layer: the bottom one (imports PyYAML and the standard library only).
"""

from __future__ import annotations

import dataclasses
import math
import re
import types
import typing
from collections.abc import Sequence
from pathlib import Path

import yaml  # PyYAML, a dependency of drake (its yaml_load uses it too)

__all__ = [
    "MAX_VALUE_CHARS",
    "ConfigError",
    "DuplicateKeyError",
    "FieldError",
    "YamlLoader",
    "check_type",
    "choice",
    "gains",
    "integer",
    "load_yaml",
    "nonnegative",
    "number",
    "positive",
    "read_yaml",
    "short_repr",
    "vector",
    "yaml_error_line",
]

#: Longest shown value in an error message (characters).
MAX_VALUE_CHARS = 80


def short_repr(value) -> str:
    """repr(value), cut to MAX_VALUE_CHARS characters (with '...')."""
    text = repr(value)
    if len(text) > MAX_VALUE_CHARS:
        text = text[: MAX_VALUE_CHARS - 3] + "..."
    return text


# ------------------------------------------------------------------ the error


class ConfigError(ValueError):
    """A bad config: ``str(error)`` is one line, file: field: what was expected.

    Attributes:
        filename: the file ("" when not known).
        field: the dotted field (``trajectory.frequency``), or None.
        message: what was expected (and found).
    """

    def __init__(self, filename, field: str | None, message: str):
        self.filename = "" if filename is None else str(filename)
        self.field = field
        self.message = message
        where = [w for w in (self.filename, field) if w]
        super().__init__(": ".join([*where, message]))

    def __reduce__(self):
        # Picklable (a worker process's error reaches the parent intact),
        # whatever the subclass's constructor takes.
        return _restore, (type(self), self.args, dict(self.__dict__))


def _restore(cls, args, state):
    error = cls.__new__(cls)
    error.args = args
    error.__dict__.update(state)
    return error


class FieldError(ConfigError):
    """A config field holds a bad value. str(): ``FIELD: expected ..., got ...``."""

    def __init__(self, field: str, expected: str, value=None, *, found: str = ""):
        self.expected = expected
        message = f"expected {expected}, got {found or short_repr(value)}"
        super().__init__(None, field, message)


# ----------------------------------------------------------------- the checks


def _is_number(value) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def number(field: str, value, *, low: float | None = None, strict: bool = True):
    """A finite number (> low if strict, else >= low, when low is given)."""
    bound = ""
    if low is not None:
        bound = f" {'>' if strict else '>='} {low:g}"
    ok = _is_number(value) and math.isfinite(value)
    if ok and low is not None:
        ok = value > low if strict else value >= low
    if not ok:
        raise FieldError(field, f"a finite number{bound}", value)
    return float(value)


def positive(field: str, value) -> float:
    """A finite number > 0."""
    return number(field, value, low=0.0)


def nonnegative(field: str, value) -> float:
    """A finite number >= 0."""
    return number(field, value, low=0.0, strict=False)


def integer(field: str, value, *, low: int | None = None, high: int | None = None):
    """An integer in [low, high) (bounds optional)."""
    ok = isinstance(value, int) and not isinstance(value, bool)
    ok = ok and (low is None or value >= low) and (high is None or value < high)
    if not ok:
        parts = []
        if low is not None:
            parts.append(f">= {low}")
        if high is not None:
            parts.append(f"< {high}")
        raise FieldError(field, "an integer " + " and ".join(parts), value)
    return int(value)


def choice(field: str, value, options: Sequence[str]) -> str:
    """One of ``options``."""
    if value not in options:
        raise FieldError(field, f"one of {list(options)}", value)
    return value


def vector(
    field: str,
    value,
    size: int,
    *,
    low: float | None = None,
    strict: bool = True,
) -> list[float]:
    """A list of ``size`` finite numbers (each > low or >= low when given)."""
    what = f"a list of {size} finite numbers"
    if low is not None:
        what += f" {'>' if strict else '>='} {low:g}"
    if not isinstance(value, list | tuple):
        raise FieldError(field, what, value)
    if len(value) != size:
        raise FieldError(
            field,
            what,
            found=f"{len(value)} entr{'y' if len(value) == 1 else 'ies'}: "
            f"{short_repr(list(value))}",
        )
    for i, x in enumerate(value):
        number(f"{field}[{i}]", x, low=low, strict=strict)
    return [float(x) for x in value]


def gains(
    field: str, value, size: int, *, low: float | None = 0.0, strict: bool = True
) -> None:
    """A gain vector: empty (the robot's default) or :func:`vector`'s ``size``
    finite numbers (> low if strict, else >= low)."""
    if isinstance(value, list | tuple) and len(value) == 0:
        return
    vector(field, value, size, low=low, strict=strict)


# ------------------------------------------------------------ the type check


def _type_name(tp) -> str:
    return getattr(tp, "__name__", str(tp))


def _struct_fields(tp) -> dict | None:
    """{field: type} of a dataclass or of a pydrake struct (its ``__fields__``,
    e.g. SimulatorConfig); None for any other type."""
    if dataclasses.is_dataclass(tp):
        hints = typing.get_type_hints(tp)
        return {f.name: hints[f.name] for f in dataclasses.fields(tp)}
    fields = getattr(tp, "__fields__", None) if isinstance(tp, type) else None
    if isinstance(fields, tuple) and all(
        hasattr(f, "name") and hasattr(f, "type") for f in fields
    ):
        return {f.name: f.type for f in fields}
    return None


def check_type(value, tp, path: str, filename) -> None:
    """Checks a raw YAML value against a dataclass field type, recursively
    (dataclasses and pydrake structs such as SimulatorConfig).

    A tagged union (``controller: !Pid {...}``, read as the mapping plus
    ``_tag``) picks the alternative of the tag (untagged: the first one).

    Raises:
        ConfigError: naming ``filename`` and the dotted ``path``.
    """
    origin = typing.get_origin(tp)
    hints = _struct_fields(tp)
    if hints is not None:
        if not isinstance(value, dict):
            raise ConfigError(
                filename, path, f"expected a mapping, got {short_repr(value)}"
            )
        for key, sub in value.items():
            if key not in hints:
                known = ", ".join(hints)
                raise ConfigError(
                    filename,
                    f"{path}.{key}" if path else key,
                    f"unknown key (known keys: {known})",
                )
            check_type(sub, hints[key], f"{path}.{key}" if path else key, filename)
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
            check_type(
                {k: v for k, v in value.items() if k != "_tag"}, chosen, path, filename
            )
            return
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                check_type(value, arg, path, filename)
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
            check_type(sub, item, f"{path}[{i}]", filename)
        return
    if origin is dict:
        key_type, item = typing.get_args(tp) or (str, typing.Any)
        if not isinstance(value, dict):
            raise ConfigError(filename, path, f"expected a mapping, got {value!r}")
        for key, sub in value.items():
            check_type(key, key_type, f"{path}", filename)
            check_type(sub, item, f"{path}.{key}", filename)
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


# ------------------------------------------------------------- the YAML reader


class YamlLoader(yaml.SafeLoader):
    """PyYAML's safe loader with YAML 1.2 floats and no duplicated keys."""


# YAML 1.2 core schema floats: 1e-6, 1E+3, .5, 5., -.inf, .nan (YAML 1.1 wants a
# dot in the mantissa and a sign in the exponent).
_FLOAT = re.compile(
    r"""^(?:[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?
    |[-+]?\.(?:inf|Inf|INF)
    |\.(?:nan|NaN|NAN))$""",
    re.X,
)
YamlLoader.yaml_implicit_resolvers = {
    k: [(tag, regexp) for tag, regexp in v if tag != "tag:yaml.org,2002:float"]
    for k, v in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
YamlLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float", _FLOAT, list("-+0123456789.")
)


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


YamlLoader.add_constructor(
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


YamlLoader.add_multi_constructor("!", _construct_tagged)


def yaml_error_line(err: Exception) -> str:
    """One line for a PyYAML error: where (line, column) and what."""
    mark = getattr(err, "problem_mark", None)
    problem = getattr(err, "problem", None) or " ".join(str(err).split())
    context = getattr(err, "context", None)
    where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
    return f"{where}{problem}" + (f" ({context})" if context else "")


def load_yaml(stream):
    """The raw content of YAML text or an open file, read as :func:`read_yaml`
    does; raises PyYAML's errors (DuplicateKeyError for a key given twice)."""
    return yaml.load(stream, Loader=YamlLoader)  # noqa: S506 - a SafeLoader


def read_yaml(path: str | Path):
    """The raw content of a YAML file: YAML 1.2 floats, duplicated keys rejected.

    Raises:
        ConfigError: not valid YAML, or a key given twice.
    """
    try:
        with open(path, encoding="utf-8") as f:
            return load_yaml(f)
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
