"""Field checks shared by the experiment configs' ``validate`` functions.

They live in :mod:`drakeft.schema` (the one config schema's checks, YAML reader
and error type); this module keeps the first names importable.

A failed check raises :class:`FieldError`, a :class:`drakeft.schema.ConfigError`
(a ValueError) that knows the field (dotted path, e.g. ``trajectory.frequency``)
and says what was expected and what was found, with the found value cut to
:data:`MAX_VALUE_CHARS` characters. The CLI prints it as
``drakeft: bad config: FILE: FIELD: expected ..., got ...``.

Layer: numerics-free helpers; imports nothing of drakeft but drakeft.schema.
"""

from __future__ import annotations

from drakeft.schema import (
    MAX_VALUE_CHARS,
    ConfigError,
    FieldError,
    choice,
    gains,
    integer,
    nonnegative,
    number,
    positive,
    short_repr,
    vector,
)

__all__ = [
    "MAX_VALUE_CHARS",
    "ConfigError",
    "FieldError",
    "choice",
    "gains",
    "integer",
    "nonnegative",
    "number",
    "positive",
    "short_repr",
    "vector",
]
