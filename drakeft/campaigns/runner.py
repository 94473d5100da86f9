"""The benchmark runner: the grid's cells on Dask distributed, results streamed.

Each cell (drakeft.campaigns.cell.run_cell) is one task on a Dask worker. By
default the runner starts a distributed.LocalCluster with one single-threaded
worker process per core (Drake and numba hold the GIL: threads would not run in
parallel); ``scheduler="tcp://host:8786"`` uses an existing cluster unchanged.
The client process writes every finished cell at once to DIR/results.csv (one
flushed, fsynced line per cell) and its convergence curve to
DIR/curves/<cell>.npy, so a killed campaign loses at most the cells that were
running; ``resume=True`` skips the cells already in results.csv. At the end it
writes DIR/results.parquet (when pyarrow is installed) and DIR/report.md.
"""

from __future__ import annotations

import csv
import logging
import math
import os
import re
import sys
import time
from pathlib import Path
from typing import TextIO

import numpy as np

from drakeft.campaigns.cell import run_cell
from drakeft.campaigns.config import BenchmarkConfig, Cell, expand_cells

__all__ = ["COLUMNS", "BenchmarkError", "read_results", "run_benchmark"]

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


def curve_name(key: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.+-]", "_", key) + ".npy"


def read_results(path: Path) -> list[dict]:
    """The complete rows of results.csv (a torn last line is dropped), typed."""
    rows = []
    if not path.is_file():
        return rows
    with path.open(newline="") as f:
        reader = csv.reader(f)
        header = next(reader, None)
        if header is None:
            return rows
        for values in reader:
            if len(values) != len(header):
                continue
            row = dict(zip(header, values, strict=True))
            if row.get("cell", "") == "":
                continue
            for k in _NUMERIC & row.keys():
                row[k] = float(row[k]) if row[k] != "" else math.nan
            row["seed"] = int(row["seed"])
            row["diverged"] = row["diverged"] == "True"
            rows.append(row)
    return rows


def _format(value) -> str:
    if isinstance(value, float):
        return repr(value)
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


def run_benchmark(
    config: BenchmarkConfig,
    out: str | Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    stream: TextIO | None = None,
) -> dict:
    """Runs the grid's cells (see the module docstring); returns a summary dict
    (cells, run, skipped, failed, wall_time_s).

    Raises:
        BenchmarkError: results.csv exists without ``resume``, bad ``workers``, or
            the scheduler cannot be reached.
    """
    stream = sys.stderr if stream is None else stream
    if workers is not None and scheduler is not None:
        raise BenchmarkError("give either workers or scheduler, not both")
    if workers is not None and (isinstance(workers, bool) or workers < 1):
        raise BenchmarkError(f"workers must be >= 1, got {workers}")
    out = Path(out)
    csv_path = out / "results.csv"
    if csv_path.exists() and not resume:
        raise BenchmarkError(f"{csv_path} exists: pass --resume, or another --out")
    cells = expand_cells(config)
    previous = read_results(csv_path) if resume else []
    done = {r["cell"] for r in previous}
    todo = [c for c in cells if c.key not in done]
    out.mkdir(parents=True, exist_ok=True)
    (out / "curves").mkdir(exist_ok=True)
    # Rewrite the finished rows (drops a torn last line of a killed campaign).
    with csv_path.open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(COLUMNS)
        for row in previous:
            writer.writerow([_format(row.get(c, "")) for c in COLUMNS])
    progress = _Progress(len(cells), len(cells) - len(todo), stream)
    t0 = time.perf_counter()
    if todo:
        client, cluster = _connect(workers, scheduler)
        try:
            _run_cells(client, todo, out, csv_path, progress)
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    progress.finish()
    rows = read_results(csv_path)
    _write_parquet(rows, out / "results.parquet")
    from drakeft.campaigns.report import write_report

    write_report(config, rows, out)
    return {
        "cells": len(cells),
        "run": len(todo),
        "skipped": len(cells) - len(todo),
        "failed": sum(1 for r in rows if r["error"]),
        "wall_time_s": time.perf_counter() - t0,
    }


def _run_cells(client, todo: list[Cell], out: Path, csv_path: Path, progress):
    from distributed import as_completed

    futures = {}
    for cell in todo:
        future = client.submit(run_cell, cell, pure=False)
        futures[future] = cell
    left = len(futures)
    with csv_path.open("a", newline="") as f:
        writer = csv.writer(f)
        for future in as_completed(futures):
            cell = futures[future]
            try:
                row, curve = future.result()
            except Exception as e:  # the worker died (KilledWorker) or similar
                row, curve = _failed_row(cell, e), None
            row["cell"] = cell.key
            if curve is not None:
                np.save(out / "curves" / curve_name(cell.key), curve)
            writer.writerow([_format(row.get(c, "")) for c in COLUMNS])
            f.flush()
            os.fsync(f.fileno())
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
    tmp = path.with_suffix(".parquet.tmp")
    pq.write_table(table, tmp)
    os.replace(tmp, path)
    return True
