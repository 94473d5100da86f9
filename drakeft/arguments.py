"""argparse types shared by drakeft's subcommands: one-line messages that say
what was expected (drakeft.cli prints them as ``drakeft: argument FLAG: ...``)."""

from __future__ import annotations

import argparse
import math

__all__ = [
    "int_at_least",
    "nonnegative",
    "positive_int",
    "positive_seconds",
    "probability",
]


def _finite(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        return float("nan")


def positive_seconds(text: str) -> float:
    """A finite number of seconds > 0."""
    value = _finite(text)
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(
            f"expected a finite number of seconds > 0, got {text!r}"
        )
    return value


def nonnegative(text: str) -> float:
    """A finite number >= 0."""
    value = _finite(text)
    if not (math.isfinite(value) and value >= 0):
        raise argparse.ArgumentTypeError(f"expected a finite number >= 0, got {text!r}")
    return value


def probability(text: str) -> float:
    """A probability 0 <= P < 1."""
    value = nonnegative(text)
    if value >= 1:
        raise argparse.ArgumentTypeError(f"expected 0 <= P < 1, got {text!r}")
    return value


def int_at_least(least: int):
    """An argparse type: an integer >= ``least``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = None
        if value is None or value < least:
            raise argparse.ArgumentTypeError(
                f"expected an integer >= {least}, got {text!r}"
            )
        return value

    return parse


positive_int = int_at_least(1)
