"""Writing results so that a run never loses a user's files or half-writes output.

:func:`atomic_output_dir` gives a run a fresh hidden folder beside the output
folder and renames it into place only when the run succeeded. drakeft marks the
folders it writes with a manifest, :data:`MANIFEST` (written last, listing every
file), and replaces an existing output folder only if it holds that manifest and
nothing else than the files it lists (or is empty), unless ``force`` is given.
Anything else is refused with :class:`OutputError` before any work starts.

A run killed by SIGKILL leaves its hidden ``.NAME.partial-XXXX`` folder behind;
each holds :data:`PARTIAL_MARKER` with the owner's pid, and the next run into the
same place removes those whose owner is gone. :func:`install_signal_handlers`
makes SIGTERM and SIGHUP clean up the way Ctrl-C does.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import socket
import tempfile
from pathlib import Path

import numpy as np

#: The manifest drakeft writes last into each output folder.
MANIFEST = ".drakeft-manifest.json"
#: The marker file inside a run's temporary folder (owner pid and host).
PARTIAL_MARKER = ".drakeft-partial"


class OutputError(ValueError):
    """An output folder that drakeft must not or cannot write. One line."""


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP arrived: unwinds like Ctrl-C (a KeyboardInterrupt)."""

    def __init__(self, signum: int):
        self.signum = signum
        super().__init__(signal.Signals(signum).name)


#: The signal that asked this process to stop, once one arrived.
_requested: int | None = None
#: > 0 while a simulation runs (see deferred_signals).
_deferring = 0


def _on_signal(signum, frame):
    global _requested
    _requested = signum
    if _deferring == 0:
        raise Terminated(signum)


def install_signal_handlers() -> dict:
    """SIGINT, SIGTERM and SIGHUP raise :class:`Terminated` (a KeyboardInterrupt)
    in the main thread, so that the ``except``/``finally`` blocks that clean up
    after Ctrl-C run for all three. Inside :func:`deferred_signals` the signal
    is only recorded. Call from the main thread.

    Returns:
        The previous handlers, for :func:`restore_signal_handlers`.
    """
    global _requested
    _requested = None
    return {
        sig: signal.signal(sig, _on_signal)
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
    }


def restore_signal_handlers(previous: dict) -> None:
    """Puts back the handlers that install_signal_handlers replaced."""
    for sig, handler in previous.items():
        signal.signal(sig, handler)


@contextlib.contextmanager
def deferred_signals():
    """Records stop signals instead of raising them, then raises on exit.

    A simulation calls back into Python from C++ (LeafSystems, monitors, numba
    kernels); an exception raised by a signal handler at such a point can be
    swallowed (pybind11 clears errors while it tries overloads) or corrupt the
    C++ side (measured: a double free, a numba SystemError). So a simulation
    runs inside this block, and its monitor ends the step once a signal was
    recorded (:func:`termination_requested`); the Terminated is raised here.
    """
    global _deferring
    _deferring += 1
    try:
        yield
    finally:
        _deferring -= 1
    raise_if_terminated()


def termination_requested() -> int | None:
    """The signal number that asked this process to stop, or None."""
    return _requested


def raise_if_terminated() -> None:
    """Raises :class:`Terminated` if a stop signal arrived."""
    if _requested is not None:
        raise Terminated(_requested)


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


def _check_not_an_input(out: Path, folder: bool, what: str) -> None:
    for path in _inputs:
        if path == out:
            raise OutputError(f"{what} is an input of this command; choose another")
        if folder and out in path.parents:
            raise OutputError(
                f"{what} holds {path}, an input of this command, which replacing "
                "it would delete (even with --force); choose another"
            )


def current_umask() -> int:
    """The process's umask (read without changing it, on Linux)."""
    with contextlib.suppress(OSError, ValueError):
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _files(folder: Path) -> list[str]:
    """Every file and symlink below ``folder`` (relative POSIX paths, sorted)."""
    out = []
    for root, dirs, files in os.walk(folder):
        base = Path(root).relative_to(folder)
        out += [(base / f).as_posix() for f in files]
        out += [(base / d).as_posix() for d in dirs if Path(root, d).is_symlink()]
    return sorted(out)


def read_manifest(folder: str | Path) -> dict | None:
    """The manifest of a drakeft output folder, or None if it has none."""
    path = Path(folder) / MANIFEST
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict) or not isinstance(data.get("files"), list):
        return None
    return data


def write_manifest(folder: str | Path, **info) -> Path:
    """Writes the manifest listing every file now in ``folder`` (call last)."""
    folder = Path(folder)
    files = [f for f in _files(folder) if f != MANIFEST]
    data = {"written_by": "drakeft", **info, "files": files}
    path = folder / MANIFEST
    path.write_text(json.dumps(data, indent=2) + "\n")
    return path


def _is_replaceable(out_dir: Path) -> str | None:
    """None if drakeft may replace ``out_dir``; else why not."""
    if not any(out_dir.iterdir()):
        return None
    present = _files(out_dir)
    manifest = read_manifest(out_dir)
    if manifest is None:
        return (
            f"{out_dir} exists and was not written by drakeft (no {MANIFEST}); "
            "choose another --out, or pass --force to replace it"
        )
    listed = set(manifest["files"]) | {MANIFEST}
    extra = [f for f in present if f not in listed]
    if extra:
        return (
            f"{out_dir} holds files drakeft did not write ({extra[0]}"
            + (f" and {len(extra) - 1} more" if len(extra) > 1 else "")
            + "); choose another --out, or pass --force to replace it"
        )
    return None


def _guard(out_dir: Path) -> None:
    """Refuses folders whose replacement would remove the user's working place,
    even with force."""
    cwd = Path.cwd().resolve()
    for name, place in (("the current folder", cwd), ("the home folder", Path.home())):
        with contextlib.suppress(OSError, RuntimeError):
            place = place.resolve()
            if place == out_dir or out_dir in place.parents:
                raise OutputError(f"{out_dir} holds {name}; choose another --out")
    if out_dir.parent == out_dir:
        raise OutputError(f"{out_dir} is a filesystem root; choose another --out")


def _owner_alive(marker: Path) -> bool:
    try:
        info = json.loads(marker.read_text())
        pid, host = int(info["pid"]), str(info["host"])
    except (OSError, ValueError, KeyError, TypeError):
        return True  # unreadable: leave it alone
    return _process_alive(pid, host)


def _process_alive(pid: int, host: str) -> bool:
    """False only if process ``pid`` of this host is known to be gone."""
    if host != socket.gethostname():
        return True  # cannot tell
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_stale_partials(out_dir: str | Path) -> list[Path]:
    """Removes ``.NAME.partial-*`` folders beside ``out_dir`` left by killed runs.

    Only folders of exactly drakeft's naming that hold :data:`PARTIAL_MARKER`
    whose owner process is gone are removed. Returns them.
    """
    out_dir = Path(out_dir).resolve()
    removed = []
    prefix = f".{out_dir.name}.partial-"
    if not out_dir.parent.is_dir():
        return removed
    for p in out_dir.parent.iterdir():
        if not p.name.startswith(prefix) or p.is_symlink() or not p.is_dir():
            continue
        marker = p / PARTIAL_MARKER
        if marker.is_file() and not _owner_alive(marker):
            shutil.rmtree(p, ignore_errors=True)
            removed.append(p)
    return removed


def _partial_file_prefix(out: Path) -> str:
    """The name prefix of ``out``'s temporary file: ``.NAME.partial-PID@HOST-``
    (mkstemp appends random letters, digits and underscores)."""
    return f".{out.name}.partial-{os.getpid()}@{socket.gethostname()}-"


def remove_stale_partial_files(out: str | Path) -> list[Path]:
    """Removes ``.NAME.partial-PID@HOST-XXXX`` files beside the file ``out``
    left by killed runs (SIGKILL: no cleanup ran). Only regular files of
    exactly that naming whose owner process on this host is gone are removed.
    Returns them."""
    out = Path(out)
    prefix = f".{out.name}.partial-"
    removed = []
    if not out.parent.is_dir():
        return removed
    for p in out.parent.iterdir():
        if not p.name.startswith(prefix) or p.is_symlink() or not p.is_file():
            continue
        pid, sep, rest = p.name[len(prefix) :].partition("@")
        host, dash, suffix = rest.rpartition("-")
        if not (sep and dash and pid.isdigit() and host and suffix):
            continue
        if not _process_alive(int(pid), host):
            with contextlib.suppress(OSError):
                p.unlink()
                removed.append(p)
    return removed


def check_output_dir(out_dir: str | Path, force: bool = False) -> Path:
    """Checks, before any work, that ``out_dir`` may be (re)placed; returns it
    resolved.

    Raises:
        OutputError: ``out_dir`` is a file, a non-empty folder drakeft did not
            write (unless force), holds the current or home folder, or its
            parent cannot be created or written.
    """
    out_dir = Path(out_dir).expanduser().resolve()
    _guard(out_dir)
    _check_not_an_input(out_dir, True, str(out_dir))
    if out_dir.exists() and not out_dir.is_dir():
        raise OutputError(f"{out_dir} exists and is not a folder")
    if out_dir.is_dir() and not force:
        reason = _is_replaceable(out_dir)
        if reason is not None:
            raise OutputError(reason)
    parent = out_dir.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise OutputError(f"cannot create {parent}: {e.strerror}") from None
    if not parent.is_dir():
        raise OutputError(f"{parent} is not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"cannot write in {parent} (permission denied)")
    return out_dir


@contextlib.contextmanager
def atomic_output_dir(out_dir: str | Path, force: bool = False, **manifest_info):
    """Yields a fresh temporary folder beside ``out_dir``; renames it on success.

    Before yielding it checks ``out_dir`` (:func:`check_output_dir`) and removes
    stale partial folders of killed runs. On any exception (KeyboardInterrupt and
    :class:`Terminated` included) the temporary folder is removed and
    ``out_dir`` is left as it was. On success the manifest is written into the
    folder, and an existing ``out_dir`` is replaced as a whole. The folders get
    the user's umask (0777 & ~umask).

    Raises:
        OutputError: see check_output_dir; raised before yielding.
    """
    out_dir = check_output_dir(out_dir, force)
    remove_stale_partials(out_dir)
    try:
        tmp = Path(
            tempfile.mkdtemp(prefix=f".{out_dir.name}.partial-", dir=out_dir.parent)
        )
    except OSError as e:
        raise OutputError(f"cannot write in {out_dir.parent}: {e.strerror}") from None
    try:
        # mkdtemp makes 0700; the results get the mode of any folder the user makes.
        os.chmod(tmp, 0o777 & ~current_umask())
        (tmp / PARTIAL_MARKER).write_text(
            json.dumps({"pid": os.getpid(), "host": socket.gethostname()}) + "\n"
        )
        yield tmp
        raise_if_terminated()
        (tmp / PARTIAL_MARKER).unlink()
        write_manifest(tmp, **manifest_info)
        # Again: the folder may have changed during the run.
        check_output_dir(out_dir, force)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    # No signal may land between the two renames (it would hide the old folder).
    signals = {signal.SIGINT, signal.SIGTERM, signal.SIGHUP}
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, signals)
    try:
        _swap(tmp, out_dir)
    except OSError as e:
        shutil.rmtree(tmp, ignore_errors=True)
        raise OutputError(f"cannot replace {out_dir}: {e.strerror}") from None
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def _swap(tmp: Path, out_dir: Path) -> None:
    """Renames tmp to out_dir, replacing an existing out_dir as a whole."""
    if not out_dir.exists():
        tmp.rename(out_dir)
        return
    old = out_dir.with_name(f".{out_dir.name}.old-{tmp.name.rsplit('-', 1)[-1]}")
    out_dir.rename(old)
    try:
        tmp.rename(out_dir)
    except OSError:
        old.rename(out_dir)
        raise
    shutil.rmtree(old, ignore_errors=True)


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
    _check_not_an_input(out, False, f"{flag} {raw}")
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
            fd, name = tempfile.mkstemp(
                prefix=_partial_file_prefix(out), dir=out.parent
            )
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


def _to_jsonable(x):
    if isinstance(x, dict):
        return {str(k): _to_jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_to_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _to_jsonable(x.tolist())
    if isinstance(x, np.floating | float):
        x = float(x)
        return x if np.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def write_json(path: str | Path, data) -> None:
    """Writes ``data`` as indented JSON; numpy values become plain numbers and
    non-finite floats become null."""
    Path(path).write_text(json.dumps(_to_jsonable(data), indent=2) + "\n")
