"""Output folders: the manifest, the hidden partial folders of a run, and
:func:`check_output_dir` / :func:`atomic_output_dir`.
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

from drakeft.io.inputs import OutputError, check_not_an_input
from drakeft.io.signals import raise_if_terminated

#: The manifest drakeft writes last into each output folder.
MANIFEST = ".drakeft-manifest.json"
#: The marker file inside a run's temporary folder (owner pid and host).
PARTIAL_MARKER = ".drakeft-partial"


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


def partial_file_prefix(out: Path) -> str:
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
    check_not_an_input(out_dir, True, str(out_dir))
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
