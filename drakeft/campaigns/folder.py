"""The output folder DIR of a benchmark campaign: which folders a campaign may
write into, its manifest, its lock, and results.csv made ready to append to (see
drakeft.campaigns.runner).
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import re
from dataclasses import dataclass
from pathlib import Path

from drakeft.campaigns.errors import BenchmarkRefused
from drakeft.campaigns.results import HEADER, ResultsScan, foreign_header
from drakeft.io import (
    MANIFEST,
    OutputError,
    atomic_output_file,
    check_output_dir,
    deferred_signals,
    read_manifest,
)

__all__ = [
    "LOCK",
    "OUTPUTS",
    "FolderBefore",
    "campaign_lock",
    "check_benchmark_out",
    "check_listed",
    "prepare_results",
    "remove_stale_partials",
    "write_manifest",
]

#: The lock file in DIR: held (flock) while a campaign writes into DIR.
LOCK = ".drakeft-benchmark.lock"
#: The files a campaign writes into DIR, besides curves/<cell>.npy, LOCK and the
#: manifest.
OUTPUTS = (
    "results.csv",
    "results.parquet",
    "report.md",
    "box_final_error.png",
    "convergence.png",
)


def _tree(folder: Path) -> list[str]:
    """Every file and symlink below ``folder`` (relative POSIX paths)."""
    out = []
    for root, dirs, files in os.walk(folder):
        base = Path(root).relative_to(folder)
        out += [(base / f).as_posix() for f in files]
        out += [(base / d).as_posix() for d in dirs if Path(root, d).is_symlink()]
    return out


def _is_ours(name: str) -> bool:
    """A name a campaign writes (the manifest and the lock aside)."""
    return name in OUTPUTS or bool(re.fullmatch(r"curves/[^/.][^/]*\.npy", name))


def _has_header(path: Path) -> bool:
    with contextlib.suppress(OSError), path.open("rb") as f:
        return f.readline(len(HEADER) + 1).rstrip(b"\r\n") == HEADER.rstrip(b"\r\n")
    return False


def _check_owner(out: Path, force: bool) -> None:
    """Refuses (unless force) a non-empty DIR that is not a benchmark folder."""
    if not any(out.iterdir()):
        return
    present = _tree(out)
    manifest = read_manifest(out)
    csv_path = out / "results.csv"
    hint = "choose another --out, or pass --force to write the benchmark into it"
    if manifest is None:
        # A campaign of drakeft before the manifest: only its own files, and a
        # results.csv with drakeft's header.
        if all(_is_ours(f) for f in present) and _has_header(csv_path):
            return
        if force:
            return
        if csv_path.is_file() and not _has_header(csv_path):
            with csv_path.open("rb") as f:
                raise OutputError(foreign_header(csv_path, f.readline(200)))
        raise OutputError(
            f"{out} exists and was not written by drakeft (no {MANIFEST}); {hint}"
        )
    if manifest.get("command") != "benchmark":
        if force:
            return
        what = manifest.get("command") or "another command"
        raise OutputError(
            f"{out} holds the results of drakeft {what}, not of a benchmark; {hint}"
        )


def check_listed(out: str | Path, force: bool) -> None:
    """Refuses (unless force) a result file in a campaign folder that its
    manifest does not list (checked under the lock: a running campaign writes
    its report before it lists it)."""
    manifest = read_manifest(out)
    if force or manifest is None or manifest.get("command") != "benchmark":
        return
    listed = set(manifest["files"])
    for name in OUTPUTS:
        path = out / name
        if (path.exists() or path.is_symlink()) and name not in listed:
            raise OutputError(
                f"{path} was not written by drakeft benchmark; move it away, "
                "choose another --out, or pass --force to replace it"
            )


def check_benchmark_out(out: str | Path, force: bool = False) -> Path:
    """Checks, before any cell runs, that a campaign may write into ``out``;
    returns it resolved. (run_benchmark checks again under the campaign lock
    that the manifest lists every result file present.)

    Refused always: a file, the current or home folder (or one holding them), a
    folder that cannot be created or written, a place where a result file would
    be a folder or a symlink. Refused unless ``force``: a non-empty folder
    without drakeft's benchmark manifest (or a campaign of drakeft from before
    the manifest).

    Raises:
        OutputError: the reason, naming the folder or the file (one line).
    """
    out = check_output_dir(out, force=True)
    if not out.is_dir():
        return out
    _check_owner(out, force)
    for name in (*OUTPUTS, MANIFEST, LOCK):
        path = out / name
        if path.is_symlink() or (path.exists() and not path.is_file()):
            raise OutputError(f"{path} exists and is not a regular file")
    curves = out / "curves"
    if curves.is_symlink() or (curves.exists() and not curves.is_dir()):
        raise OutputError(f"{curves} exists and is not a folder")
    if not os.access(out, os.W_OK | os.X_OK):
        raise OutputError(f"cannot write in {out} (permission denied)")
    return out


@contextlib.contextmanager
def campaign_lock(out: Path):
    """Holds the campaign lock of ``out`` (non-blocking flock on LOCK)."""
    path = out / LOCK
    try:
        flags = os.O_RDWR | os.O_CREAT | os.O_CLOEXEC | os.O_NOFOLLOW
        fd = os.open(path, flags, 0o666)
    except OSError as e:
        raise OutputError(f"cannot write in {out}: {e.strerror}") from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            pid = os.read(fd, 32).decode(errors="replace").strip()
            who = f" (pid {pid})" if pid.isdigit() else ""
            raise BenchmarkRefused(
                f"{out} is in use by another drakeft benchmark{who}; wait for it "
                "to finish, or choose another --out"
            ) from None
        except OSError as e:  # a file system without locks
            raise OutputError(f"cannot lock {path}: {e.strerror}") from None
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        yield
    finally:
        os.close(fd)


def remove_stale_partials(out: Path) -> None:
    """Removes the temporary files of a killed campaign (under the lock)."""
    names = (*OUTPUTS, MANIFEST)
    for p in out.iterdir():
        base = p.name[1:].split(".partial-")[0]
        stale = p.name.startswith(".") and ".partial-" in p.name and base in names
        if (stale or p.name == "results.parquet.tmp") and p.is_file():
            p.unlink()
    curves = out / "curves"
    if curves.is_dir():
        for p in curves.iterdir():
            if p.name.startswith(".") and p.name.endswith(".npy.partial"):
                p.unlink()


def _fsync_dir(folder: Path) -> None:
    with contextlib.suppress(OSError):
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def _replace_results(csv_path: Path, keep: int = 0) -> None:
    """Atomically replaces results.csv by its first ``keep`` bytes (0: by the
    header alone): a temporary file in DIR, fsync, os.replace. A stop signal
    waits until it is done (no temporary file is left behind)."""
    with deferred_signals(), atomic_output_file(csv_path, force=True) as tmp:
        with tmp.open("wb") as f:
            if keep:
                with csv_path.open("rb") as src:
                    left = keep
                    while left:
                        chunk = src.read(min(left, 1 << 20))
                        if not chunk:
                            raise OutputError(f"{csv_path} shrank while copying")
                        f.write(chunk)
                        left -= len(chunk)
            else:
                f.write(HEADER)
            f.flush()
            os.fsync(f.fileno())
    _fsync_dir(csv_path.parent)


def _only_header(csv_path: Path) -> bool:
    """Whether results.csv holds no row: empty, drakeft's header, or a torn
    header."""
    with csv_path.open("rb") as f:
        head = f.read(len(HEADER) + 3)
    return HEADER.startswith(head) or head.rstrip(b"\r\n") == HEADER.rstrip(b"\r\n")


def prepare_results(
    csv_path: Path, resume: bool, force: bool, scan: ResultsScan
) -> bool:
    """results.csv ready to append to (``scan``: its rows, read if ``resume``);
    returns whether it was (re)written."""
    if not csv_path.exists():
        _replace_results(csv_path)
        return True
    if resume:
        if not scan.header:
            _replace_results(csv_path)
        elif scan.torn:
            _replace_results(csv_path, scan.complete_bytes)
        return not scan.header or bool(scan.torn)
    if csv_path.stat().st_size == len(HEADER) and csv_path.read_bytes() == HEADER:
        return False
    if force or _only_header(csv_path):
        _replace_results(csv_path)
        return True
    raise BenchmarkRefused(
        f"{csv_path} exists: pass --resume to continue the campaign, --force to "
        "start it over, or choose another --out"
    )


def write_manifest(out: Path, complete: bool, also: tuple[str, ...] = ()) -> None:
    """The benchmark manifest: written when the campaign starts (the files it
    kept, results.csv and ``also``: the files it is about to write) and
    completed at the end (every file it wrote)."""
    present = set(_tree(out))
    if complete:
        files = {f for f in present if _is_ours(f)} | {LOCK}
    else:
        previous = read_manifest(out)
        listed = set(previous["files"]) if previous is not None else set()
        files = {f for f in listed & present if _is_ours(f)}
        files |= {"results.csv", LOCK, *also}
    data = {
        "written_by": "drakeft",
        "command": "benchmark",
        "complete": complete,
        "files": sorted(files),
    }
    with deferred_signals(), atomic_output_file(out / MANIFEST, force=True) as tmp:
        tmp.write_text(json.dumps(data, indent=2) + "\n")


@dataclass
class FolderBefore:
    """What DIR held before the campaign: what to remove if it keeps nothing."""

    folder: bool
    results: bool
    manifest: bool
    lock: bool
    curves: bool

    @classmethod
    def of(cls, out: Path) -> FolderBefore:
        return cls(
            folder=out.exists(),
            results=(out / "results.csv").exists(),
            manifest=(out / MANIFEST).exists(),
            lock=(out / LOCK).exists(),
            curves=(out / "curves").exists(),
        )

    def restore(self, out: Path) -> None:
        """Removes the files a campaign that kept nothing created."""
        for name, had in (
            ("results.csv", self.results),
            (MANIFEST, self.manifest),
            (LOCK, self.lock),
        ):
            if not had:
                with contextlib.suppress(FileNotFoundError):
                    (out / name).unlink()
        if not self.curves:
            with contextlib.suppress(OSError):
                (out / "curves").rmdir()
        if not self.folder:
            with contextlib.suppress(OSError):
                out.rmdir()
