"""Single output files (``--html``, ``design-excitation --out``):
:func:`check_output_file` and :func:`atomic_output_file`.
"""

from __future__ import annotations

import contextlib
import os
import signal
import tempfile
from pathlib import Path

from drakeft.io.folders import (
    current_umask,
    partial_file_prefix,
    remove_stale_partial_files,
)
from drakeft.io.inputs import OutputError, check_not_an_input
from drakeft.io.signals import raise_if_terminated

_FORBIDDEN_ROOTS = ("/proc", "/sys", "/dev")


def check_output_file(
    path: str | Path, force: bool = False, flag: str = "--out"
) -> Path:
    """Checks, before any work, that the single file ``path`` may be written;
    returns it resolved.

    The file rules of every command that writes one file (``--html``,
    ``design-excitation --out``): an existing file is refused unless ``force``;
    a folder, a path under a file, a special file system (/proc, /sys, /dev) or
    a folder that cannot be created or written are refused always.

    Raises:
        OutputError: the reason, naming ``flag`` and the path (one line).
    """
    raw = Path(path).expanduser()
    try:
        out = raw.resolve()
    except (OSError, RuntimeError) as e:
        raise OutputError(f"{flag} {raw}: cannot resolve the path ({e})") from None
    for root in _FORBIDDEN_ROOTS:
        if out == Path(root) or Path(root) in out.parents:
            raise OutputError(f"{flag} {raw}: {root} is not a place for results")
    if out.is_dir():
        raise OutputError(f"{flag} {raw} is a folder; name a file")
    check_not_an_input(out, False, f"{flag} {raw}")
    if out.exists() or out.is_symlink():
        if not out.is_file():
            raise OutputError(f"{flag} {raw} exists and is not a regular file")
        if not force:
            raise OutputError(
                f"{flag} {raw} exists; choose another name, or pass --force to "
                "replace it"
            )
    for parent in out.parents:
        if parent.exists():
            if not parent.is_dir():
                raise OutputError(f"{flag} {raw}: {parent} is a file, not a folder")
            break
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise OutputError(
            f"{flag} {raw}: cannot create {out.parent}: {e.strerror}"
        ) from None
    if not os.access(out.parent, os.W_OK | os.X_OK):
        raise OutputError(
            f"{flag} {raw}: cannot write in {out.parent} (permission denied)"
        )
    return out


@contextlib.contextmanager
def atomic_output_file(path: str | Path, force: bool = False, flag: str = "--out"):
    """Yields a hidden temporary path beside ``path``; renames it into place on
    success.

    :func:`check_output_file` runs before yielding and again before the rename
    (the place may have changed during the work); temporary files of killed
    runs beside ``path`` are removed first (:func:`remove_stale_partial_files`).
    On any exception (Ctrl-C and :class:`Terminated` included) the temporary
    file is removed and ``path`` is left as it was. The file gets the user's
    umask (0666 & ~umask).

    Raises:
        OutputError: see check_output_file; raised before yielding.
    """
    out = check_output_file(path, force, flag)
    remove_stale_partial_files(out)
    signals = {signal.SIGINT, signal.SIGTERM, signal.SIGHUP}
    tmp = None
    try:
        # Made with the stop signals blocked until ``tmp`` is bound, so that a
        # signal at any point removes it below.
        previous = signal.pthread_sigmask(signal.SIG_BLOCK, signals)
        try:
            fd, name = tempfile.mkstemp(prefix=partial_file_prefix(out), dir=out.parent)
            tmp = Path(name)
            os.close(fd)
        except OSError as e:
            raise OutputError(
                f"{flag} {path}: cannot write in {out.parent}: {e.strerror}"
            ) from None
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, previous)
        yield tmp
        raise_if_terminated()
        if not tmp.is_file():
            raise OutputError(f"{flag} {path}: nothing was written")
        os.chmod(tmp, 0o666 & ~current_umask())
        check_output_file(out, force, flag)
        previous = signal.pthread_sigmask(signal.SIG_BLOCK, signals)
        try:
            os.replace(tmp, out)
        except OSError as e:
            raise OutputError(
                f"{flag} {path}: cannot write {out}: {e.strerror}"
            ) from None
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, previous)
    except BaseException:
        if tmp is not None:
            with contextlib.suppress(OSError):
                tmp.unlink()
        raise
