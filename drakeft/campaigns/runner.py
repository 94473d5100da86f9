"""The benchmark runner: the grid's cells on Dask distributed, results streamed.

Each cell (drakeft.campaigns.cell.run_cell) is one task on a Dask worker. By
default the runner starts a distributed.LocalCluster with one single-threaded
worker process per core (Drake and numba hold the GIL: threads would not run in
parallel); ``scheduler="tcp://host:8786"`` uses an existing cluster unchanged.

The output folder DIR follows the rules of drakeft.io: a folder drakeft did not
write (non-empty, without a benchmark manifest :data:`drakeft.io.MANIFEST`) is
refused unless ``force``; the current or home folder and a file are refused
always. The manifest is written when the campaign starts (``complete: false``)
and completed at the end, so an interrupted campaign's folder is still
drakeft's. A lock (:data:`LOCK`, ``flock``) keeps a second campaign out of DIR.

The client process appends every finished cell at once to DIR/results.csv (one
flushed, fsynced line per cell; a stop signal waits for the line) and saves its
convergence curve to DIR/curves/<cell>.npy, so a killed campaign loses at most
the cells that were running. ``resume=True`` skips the cells of the grid that
are already in results.csv: a cell's key holds the hash of every parameter of
the cell (Cell.key), so a changed duration, gain, noise or seed reruns it. Rows
of other grids stay in results.csv but not in the report. results.csv is only
ever rewritten by atomic replacement (a temporary file in DIR, fsync,
os.replace): to start over, and to drop the torn last line of a killed
campaign. A header or a line that drakeft did not write is refused, and the
file is left as it is. At the end it writes DIR/results.parquet (when pyarrow is
installed) and DIR/report.md, both of the current grid's cells only.
"""

from __future__ import annotations

import contextlib
import csv
import fcntl
import io
import json
import logging
import math
import os
import re
import signal
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

import numpy as np

from drakeft.campaigns.cell import run_cell
from drakeft.campaigns.config import (
    KEY_HASH_DIGITS,
    BenchmarkConfig,
    Cell,
    expand_cells,
)
from drakeft.io import (
    MANIFEST,
    OutputError,
    Terminated,
    atomic_output_file,
    check_output_dir,
    deferred_signals,
    read_manifest,
)

__all__ = [
    "COLUMNS",
    "BenchmarkError",
    "BenchmarkInterrupted",
    "BenchmarkRefused",
    "check_benchmark_out",
    "read_results",
    "run_benchmark",
    "scan_results",
]

#: The columns of results.csv, in order.
COLUMNS = (
    "robot",
    "estimator",
    "kind",
    "sensors",
    "torque_noise_sigma",
    "initial_estimate",
    "seed",
    "duration",
    "final_rel_error",
    "time_to_rel_error_5pct",
    "time_to_rel_error_1pct",
    "torque_rmse_validation",
    "batch_ls_rel_error",
    "update_cost_us",
    "rejected_samples",
    "excitation",
    "wall_time_s",
    "diverged",
    "error",
    "cell",
)
_NUMERIC = {
    "torque_noise_sigma",
    "duration",
    "final_rel_error",
    "time_to_rel_error_5pct",
    "time_to_rel_error_1pct",
    "torque_rmse_validation",
    "batch_ls_rel_error",
    "update_cost_us",
    "rejected_samples",
    "excitation",
    "wall_time_s",
}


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


def _header_bytes() -> bytes:
    buffer = io.StringIO()
    csv.writer(buffer).writerow(COLUMNS)
    return buffer.getvalue().encode()


#: The first line of results.csv, as csv.writer writes it.
HEADER = _header_bytes()
_SEED = re.compile(r"[0-9]+")
_HASH = re.compile(f"[0-9a-f]{{{KEY_HASH_DIGITS}}}")
_LABEL_COLUMNS = (
    "robot",
    "estimator",
    "kind",
    "sensors",
    "torque_noise_sigma",
    "initial_estimate",
    "seed",
    "duration",
)


def curve_name(key: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.+-]", "_", key) + ".npy"


@dataclass
class ResultsScan:
    """results.csv read strictly (:func:`scan_results`).

    rows: the complete rows, typed, in file order; lines: their line numbers.
    complete_bytes: the size of the file without its torn last line. torn: 1 if
    the last line had no newline (a line being written when the campaign
    stopped; dropped), else 0. header: whether the file has drakeft's header.
    """

    rows: list[dict] = field(default_factory=list)
    lines: list[int] = field(default_factory=list)
    complete_bytes: int = 0
    torn: int = 0
    header: bool = False


def _show(text: str, limit: int = 40) -> str:
    return repr(text if len(text) <= limit else text[:limit] + "...")


def parse_row(values: list[str]) -> dict:
    """A typed row from the fields of one results.csv line.

    Raises:
        ValueError: why it is not a row drakeft wrote (one line).
    """
    if len(values) != len(COLUMNS):
        raise ValueError(f"{len(values)} fields, not {len(COLUMNS)}")
    row = dict(zip(COLUMNS, values, strict=True))
    for k in _NUMERIC:
        text = row[k]
        if text == "":
            row[k] = math.nan
            continue
        try:
            row[k] = float(text)
        except ValueError:
            reason = f"column {k!r} holds {_show(text)}, not a number"
            raise ValueError(reason) from None
    seed = row["seed"]
    if not _SEED.fullmatch(seed):
        raise ValueError(f"column 'seed' holds {_show(seed)}, not an integer >= 0")
    row["seed"] = int(seed)
    if row["diverged"] not in ("True", "False"):
        raise ValueError(
            f"column 'diverged' holds {_show(row['diverged'])}, not True or False"
        )
    row["diverged"] = row["diverged"] == "True"
    parts = row["cell"].split("|")
    own = [row["robot"], row["estimator"], row["sensors"], row["initial_estimate"]]
    if (
        parts[:4] != own
        or len(parts) not in (5, 6)  # 5: a row of drakeft before the hash
        or parts[4] != seed
        or (len(parts) == 6 and not _HASH.fullmatch(parts[5]))
    ):
        raise ValueError(
            f"its cell {_show(row['cell'], 80)} does not match its own columns "
            "(robot|estimator|sensors|initial_estimate|seed|parameter hash)"
        )
    return row


def scan_results(path: str | Path) -> ResultsScan:
    """Reads results.csv strictly: every line but a torn last one must be a row
    drakeft wrote. An empty file or a torn header holds no rows.

    Raises:
        BenchmarkRefused: a header or a line drakeft did not write (one line
            naming the file and the line); the file is not touched.
    """
    path = Path(path)
    scan = ResultsScan()
    if not path.is_file():
        return scan
    first_bad, bad = None, 0
    with path.open("rb") as f:
        offset = 0
        for lineno, raw in enumerate(f, start=1):
            if not raw.endswith(b"\n"):
                if lineno == 1 and not HEADER.startswith(raw):
                    raise BenchmarkRefused(_foreign_header(path, raw))
                scan.torn = 1 if lineno > 1 else 0
                break
            offset += len(raw)
            if lineno == 1:
                if raw.rstrip(b"\r\n") != HEADER.rstrip(b"\r\n"):
                    raise BenchmarkRefused(_foreign_header(path, raw))
                scan.header = True
                scan.complete_bytes = offset
                continue
            try:
                text = raw.decode("utf-8")
                values = next(csv.reader([text]), [])
                row = parse_row(values)
            except (ValueError, csv.Error) as e:  # UnicodeDecodeError included
                bad += 1
                if first_bad is None:
                    why = "not UTF-8 text" if isinstance(e, UnicodeError) else str(e)
                    first_bad = (lineno, why)
                continue
            scan.rows.append(row)
            scan.lines.append(lineno)
            scan.complete_bytes = offset
    if first_bad is not None:
        raise BenchmarkRefused(_bad_line(path, *first_bad, bad))
    return scan


def _foreign_header(path: Path, raw: bytes) -> str:
    first = raw.decode("utf-8", "replace").rstrip("\r\n")
    return (
        f"{path} was not written by drakeft benchmark (its header is "
        f"{_show(first)}); it is left as it is: choose another --out"
    )


def _bad_line(path: Path, lineno: int, reason: str, count: int = 1) -> str:
    more = "" if count == 1 else f"; {count} such lines in all"
    lines = "that line" if count == 1 else f"those {count} lines"
    return (
        f"{path} line {lineno} is not a row drakeft wrote ({reason}{more}); the "
        f"file is left as it is: fix or delete {lines}, or choose another --out"
    )


def read_results(path: str | Path) -> list[dict]:
    """The complete rows of results.csv (a torn last line is dropped), typed.

    Raises:
        BenchmarkRefused: see :func:`scan_results`.
    """
    return scan_results(path).rows


def _format(value) -> str:
    if isinstance(value, float):
        return repr(float(value))
    return str(value)


class _Progress:
    """One live line: cells done / total, failures, cells left, elapsed, ETA."""

    def __init__(self, total: int, skipped: int, stream: TextIO):
        self.total, self.skipped = total, skipped
        self.stream = stream
        self.tty = getattr(stream, "isatty", lambda: False)()
        self.t0 = time.perf_counter()
        self.done = 0
        self.failed = 0
        self._last = -math.inf

    def update(self, left: int, force: bool = False) -> None:
        now = time.perf_counter()
        if not force and now - self._last < (0.5 if self.tty else 30.0):
            return
        self._last = now
        elapsed = now - self.t0
        todo = self.total - self.skipped
        if self.done:
            eta = f"ETA {_duration(elapsed / self.done * (todo - self.done))}"
        else:
            eta = "starting"
        line = (
            f"benchmark: {self.skipped + self.done}/{self.total} cells, "
            f"{self.failed} failed, {left} left, "
            f"{_duration(elapsed)} elapsed, {eta}"
        )
        if self.tty:
            self.stream.write("\r" + line + "\033[K")
        else:
            self.stream.write(line + "\n")
        self.stream.flush()

    def finish(self) -> None:
        self.update(0, force=True)
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()


def _duration(seconds: float) -> str:
    seconds = int(round(seconds))
    if seconds < 60:
        return f"{seconds}s"
    if seconds < 3600:
        return f"{seconds // 60}m{seconds % 60:02d}s"
    return f"{seconds // 3600}h{seconds % 3600 // 60:02d}m"


def _connect(workers: int | None, scheduler: str | None):
    from distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            return Client(scheduler, timeout="5s"), None
        except (OSError, TimeoutError, ValueError) as e:
            msg = " ".join(str(e).split()) or type(e).__name__
            raise BenchmarkError(
                f"cannot reach the Dask scheduler at {scheduler}: {msg[:200]}"
            ) from None
    n = workers if workers is not None else (os.cpu_count() or 1)
    cluster = LocalCluster(
        n_workers=n,
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,
        silence_logs=logging.ERROR,
    )
    return Client(cluster), cluster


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
                raise OutputError(_foreign_header(csv_path, f.readline(200)))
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


def _check_listed(out: str | Path, force: bool) -> None:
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
def _locked(out: Path):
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


def _remove_stale_partials(out: Path) -> None:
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


def _prepare_results(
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


def _write_manifest(out: Path, complete: bool, also: tuple[str, ...] = ()) -> None:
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


def _split(
    scan: ResultsScan, cells: dict[str, Cell], csv_path: Path
) -> tuple[dict[str, dict], int, int]:
    """(rows of the grid's cells by key, rows of other cells, duplicate rows)."""
    current, other, duplicates = {}, 0, 0
    first_bad, bad = None, 0
    for row, lineno in zip(scan.rows, scan.lines, strict=True):
        cell = cells.get(row["cell"])
        if cell is None:
            other += 1
            continue
        labels = cell.labels
        wrong = [k for k in _LABEL_COLUMNS if row[k] != labels[k]]
        if wrong:
            bad += 1
            if first_bad is None:
                k = wrong[0]
                first_bad = (
                    lineno,
                    f"column {k!r} holds {_show(str(row[k]))} but its cell has "
                    f"{_show(str(labels[k]))}",
                )
            continue
        if row["cell"] in current:
            duplicates += 1
            continue
        current[row["cell"]] = row
    if first_bad is not None:
        raise BenchmarkRefused(_bad_line(csv_path, *first_bad, bad))
    return current, other, duplicates


@dataclass
class _Before:
    """What DIR held before the campaign: what to remove if it keeps nothing."""

    folder: bool
    results: bool
    manifest: bool
    lock: bool
    curves: bool

    @classmethod
    def of(cls, out: Path) -> _Before:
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


def run_benchmark(
    config: BenchmarkConfig,
    out: str | Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    force: bool = False,
    stream: TextIO | None = None,
) -> dict:
    """Runs the grid's cells (see the module docstring); returns a summary dict
    (cells, run, skipped, failed, other_rows, duplicate_rows, torn_lines,
    wall_time_s).

    Raises:
        OutputError: ``out`` may not be written (see check_benchmark_out).
        BenchmarkRefused: results.csv exists without ``resume`` or ``force``, it
            holds a header or a line drakeft did not write, or another campaign
            holds ``out``.
        BenchmarkError: bad ``workers``, or the scheduler cannot be reached.
        BenchmarkInterrupted: Ctrl-C, SIGTERM or SIGHUP; the finished cells are
            in results.csv.
    """
    stream = sys.stderr if stream is None else stream
    if workers is not None and scheduler is not None:
        raise BenchmarkError("give either workers or scheduler, not both")
    if workers is not None and (isinstance(workers, bool) or workers < 1):
        raise BenchmarkError(f"workers must be >= 1, got {workers}")
    out = check_benchmark_out(out, force)
    cells = expand_cells(config)
    by_key = {c.key: c for c in cells}  # (a key hashes the cell: computed once)
    before = _Before.of(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise OutputError(f"cannot create {out}: {e.strerror}") from None
    csv_path = out / "results.csv"
    progress = _Progress(len(cells), 0, stream)
    current: dict[str, dict] = {}
    counted = rewritten = False
    try:
        if not before.manifest:
            # Marks the folder as a campaign's before the lock file appears.
            _write_manifest(out, complete=False)
        with _locked(out):
            _check_listed(out, force)
            _remove_stale_partials(out)
            scan = scan_results(csv_path) if resume else ResultsScan()
            current, other, duplicates = _split(scan, by_key, csv_path)
            counted = True
            rewritten = _prepare_results(csv_path, resume, force, scan)
            _write_manifest(out, complete=False)
            (out / "curves").mkdir(exist_ok=True)
            if resume:
                line = _resume_line(csv_path, scan, current, other, duplicates)
                print(line, file=stream)
            todo = [(k, c) for k, c in by_key.items() if k not in current]
            progress.skipped = len(cells) - len(todo)
            t0 = time.perf_counter()
            if todo:
                client = cluster = None
                try:
                    with deferred_signals():
                        client, cluster = _connect(workers, scheduler)
                    _run_cells(client, todo, out, csv_path, progress, current)
                finally:
                    if client is not None:
                        client.close()
                    if cluster is not None:
                        cluster.close()
            progress.finish()
            rows = [current[k] for k in by_key]
            from drakeft.campaigns.report import write_report

            # A stop signal waits for the report (a few seconds at most).
            with deferred_signals():
                _write_manifest(out, complete=False, also=OUTPUTS)
                _write_parquet(rows, out / "results.parquet")
                write_report(config, rows, out)
                _write_manifest(out, complete=True)
    except BaseException as e:
        # Nothing to keep: no row was written and results.csv is as it was.
        keep = progress.done > 0 or (before.results and rewritten)
        if not keep:
            before.restore(out)
        if isinstance(e, KeyboardInterrupt):
            signum = e.signum if isinstance(e, Terminated) else signal.SIGINT
            raise BenchmarkInterrupted(
                signum,
                len(current) if counted else None,
                csv_path if csv_path.exists() else None,
            ) from None
        raise
    return {
        "cells": len(cells),
        "run": len(todo),
        "skipped": len(cells) - len(todo),
        "failed": sum(1 for r in rows if r["error"]),
        "other_rows": other,
        "duplicate_rows": duplicates,
        "torn_lines": scan.torn,
        "wall_time_s": time.perf_counter() - t0,
    }


def _resume_line(csv_path, scan, current, other, duplicates) -> str:
    parts = [f"{len(current)} finished cells of this grid"]
    if scan.torn:
        parts.append("dropped 1 torn last line (its cell runs again)")
    if other:
        parts.append(
            f"{other} rows of other cells or settings kept in the file, not in the "
            "report"
        )
    if duplicates:
        parts.append(f"{duplicates} duplicate rows left out of the report")
    return f"drakeft benchmark: resuming {csv_path}: " + "; ".join(parts)


def _save_curve(path: Path, curve: np.ndarray) -> None:
    tmp = path.with_name(f".{path.name}.partial")
    with tmp.open("wb") as f:
        np.save(f, curve)
    os.replace(tmp, path)


def _run_cells(
    client,
    todo: list[tuple[str, Cell]],
    out: Path,
    csv_path: Path,
    progress: _Progress,
    current: dict[str, dict],
) -> None:
    """Submits the cells; appends each finished one to results.csv and to
    ``current`` (typed as read back). A stop signal waits until the row being
    written is complete."""
    from distributed import as_completed

    futures = {}
    for key, cell in todo:
        future = client.submit(run_cell, cell, pure=False)
        futures[future] = key, cell
    left = len(futures)
    with csv_path.open("a", newline="", encoding="utf-8") as f:
        writer = csv.writer(f)
        for future in as_completed(futures):
            key, cell = futures[future]
            try:
                row, curve = future.result()
            except Exception as e:  # the worker died (KilledWorker) or similar
                row, curve = _failed_row(cell, e), None
            row["cell"] = key
            values = [_format(row.get(c, "")) for c in COLUMNS]
            typed = parse_row(values)
            with deferred_signals():
                if curve is not None:
                    _save_curve(out / "curves" / curve_name(key), curve)
                writer.writerow(values)
                f.flush()
                os.fsync(f.fileno())
                current[key] = typed
                left -= 1
                progress.done += 1
                progress.failed += bool(row["error"])
            progress.update(left)


def _failed_row(cell: Cell, e: Exception) -> dict:
    return {
        **cell.labels,
        "diverged": False,
        "error": " ".join(f"{type(e).__name__}: {e}".split())[:300],
    }


def _write_parquet(rows: list[dict], path: Path) -> bool:
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return False
    table = pa.table({c: [r.get(c) for r in rows] for c in COLUMNS})
    with atomic_output_file(path, force=True) as tmp:
        pq.write_table(table, tmp)
    return True
