"""Field checks shared by the experiment configs' ``validate`` functions.

A failed check raises :class:`FieldError`, a ValueError that knows the field
(dotted path, e.g. ``trajectory.frequency``) and says what was expected and what
was found, with the found value cut to :data:`MAX_VALUE_CHARS` characters. The
CLI prints it as ``drakeft: bad config: FILE: FIELD: expected ..., got ...``.

Layer: numerics-free helpers; imports nothing of drakeft.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

#: Longest shown value in an error message (characters).
MAX_VALUE_CHARS = 80


def short_repr(value) -> str:
    """repr(value), cut to MAX_VALUE_CHARS characters (with '...')."""
    text = repr(value)
    if len(text) > MAX_VALUE_CHARS:
        text = text[: MAX_VALUE_CHARS - 3] + "..."
    return text


class FieldError(ValueError):
    """A config field holds a bad value. str(): ``FIELD: expected ..., got ...``."""

    def __init__(self, field: str, expected: str, value=None, *, found: str = ""):
        self.field = field
        self.expected = expected
        self.message = f"expected {expected}, got {found or short_repr(value)}"
        super().__init__(f"{field}: {self.message}")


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
            field, what, found=f"{len(value)} entries: {short_repr(list(value))}"
        )
    for i, x in enumerate(value):
        number(f"{field}[{i}]", x, low=low, strict=strict)
    return [float(x) for x in value]
