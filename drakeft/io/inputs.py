"""The command's inputs (:func:`protect_inputs`): no output is, or replaces a
folder holding, one of them; :class:`OutputError`.
"""

from __future__ import annotations

import contextlib
from pathlib import Path


class OutputError(ValueError):
    """An output folder that drakeft must not or cannot write. One line."""


#: The files this command reads (drakeft.cli sets them from its arguments): an
#: output is never one of them, and a folder drakeft replaces never holds one,
#: even with force.
_inputs: tuple[Path, ...] = ()


def protect_inputs(paths) -> None:
    """Declares the files the running command reads (replacing any earlier
    declaration; ``()`` clears it). :func:`check_output_dir` then refuses a
    folder that is or holds one of them, and :func:`check_output_file` a file
    that is one, with or without force: replacing the output would delete the
    input. Paths that name no existing file are ignored."""
    global _inputs
    found = []
    for path in paths:
        with contextlib.suppress(OSError, RuntimeError, TypeError, ValueError):
            path = Path(path).expanduser()
            if path.exists():
                found.append(path.resolve())
    _inputs = tuple(found)


def check_not_an_input(out: Path, folder: bool, what: str) -> None:
    for path in _inputs:
        if path == out:
            raise OutputError(f"{what} is an input of this command; choose another")
        if folder and out in path.parents:
            raise OutputError(
                f"{what} holds {path}, an input of this command, which replacing "
                "it would delete (even with --force); choose another"
            )
