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

import csv
import logging
import math
import os
import signal
import sys
import time
from pathlib import Path
from typing import TextIO

import numpy as np

from drakeft.campaigns.cell import run_cell
from drakeft.campaigns.config import BenchmarkConfig, Cell, expand_cells
from drakeft.campaigns.errors import (
    BenchmarkError,
    BenchmarkInterrupted,
    BenchmarkRefused,
)
from drakeft.campaigns.folder import (
    LOCK,
    OUTPUTS,
    FolderBefore,
    campaign_lock,
    check_benchmark_out,
    check_listed,
    prepare_results,
    remove_stale_partials,
    write_manifest,
)
from drakeft.campaigns.report import settings_lines, write_report
from drakeft.campaigns.results import (
    COLUMNS,
    ResultsScan,
    curve_name,
    format_value,
    parse_row,
    read_results,
    scan_results,
    split_rows,
)
from drakeft.io import (
    OutputError,
    Terminated,
    atomic_output_file,
    deferred_signals,
)

__all__ = [
    "COLUMNS",
    "LOCK",
    "BenchmarkError",
    "BenchmarkInterrupted",
    "BenchmarkRefused",
    "check_benchmark_out",
    "read_results",
    "run_benchmark",
    "scan_results",
]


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
        # A cell's error reaches the runner through its future; what the
        # workers log at ERROR is the cluster's own noise, e.g. a heartbeat's
        # traceback when a signal stops the scheduler first (seen under load).
        silence_logs=logging.CRITICAL,
    )
    return Client(cluster), cluster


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
    # The settings each estimator runs with, once per (robot, sensor entry).
    for line in settings_lines(config):
        print(line, file=stream)
    by_key = {c.key: c for c in cells}  # (a key hashes the cell: computed once)
    before = FolderBefore.of(out)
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
            write_manifest(out, complete=False)
        with campaign_lock(out):
            check_listed(out, force)
            remove_stale_partials(out)
            scan = scan_results(csv_path) if resume else ResultsScan()
            current, other, duplicates = split_rows(scan, by_key, csv_path)
            counted = True
            rewritten = prepare_results(csv_path, resume, force, scan)
            write_manifest(out, complete=False)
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
            # A stop signal waits for the report (a few seconds at most).
            with deferred_signals():
                write_manifest(out, complete=False, also=OUTPUTS)
                _write_parquet(rows, out / "results.parquet")
                write_report(config, rows, out)
                write_manifest(out, complete=True)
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
            values = [format_value(row.get(c, "")) for c in COLUMNS]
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
