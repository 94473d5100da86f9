"""The errors of a benchmark campaign (``drakeft benchmark``)."""

from __future__ import annotations

import signal
from pathlib import Path

from drakeft.schema import ConfigError

__all__ = [
    "BenchmarkConfigError",
    "BenchmarkError",
    "BenchmarkInterrupted",
    "BenchmarkRefused",
]


class BenchmarkError(RuntimeError):
    """A campaign that cannot run (one line): unreachable scheduler, bad folder."""


class BenchmarkRefused(BenchmarkError):
    """A campaign refused before any cell runs, to keep a file safe (one line):
    a results.csv or a line drakeft did not write, an existing results.csv
    without resume, DIR in use by another campaign."""


class BenchmarkInterrupted(KeyboardInterrupt):
    """Ctrl-C, SIGTERM or SIGHUP stopped the campaign (a KeyboardInterrupt).

    Attributes:
        signum: the signal. finished: how many cells of the grid results.csv
        holds (None: not counted yet; the file holds every row it held).
        results: results.csv, or None if there is none.
    """

    def __init__(self, signum: int, finished: int | None, results: Path | None):
        super().__init__(signal.Signals(signum).name)
        self.signum, self.finished, self.results = signum, finished, results


class BenchmarkConfigError(ConfigError):
    """A bad benchmark grid (one line)."""

    def __init__(self, message: str):
        super().__init__(None, None, message)
