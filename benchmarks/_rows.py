"""The rows of a grid benchmark (benchmarks/real_signals_acceptance.py,
benchmarks/auto_settings_sweep.py): each cell's run on a thread pool, its row
appended to the grid's JSON-lines file and printed, flushed, as one JSON line
of the cell's label and its results as they come.
"""

from __future__ import annotations

import json
from concurrent.futures import ThreadPoolExecutor

__all__ = ["RESULT_KEYS", "keep_row", "run_grid"]

#: The results a row's printed line shows after the cell's label.
RESULT_KEYS = ("estimator_final_rel_error", "batch_ls_settled_rel_error", "wall_s")


def keep_row(path, row: dict, label_keys) -> dict:
    """Appends ``row`` to the JSON-lines file ``path`` and prints the JSON of
    its ``label_keys`` and RESULT_KEYS (null where the row has no such key);
    returns ``row``."""
    with open(path, "a") as f:
        f.write(json.dumps(row) + "\n")
    print(json.dumps({k: row.get(k) for k in (*label_keys, *RESULT_KEYS)}), flush=True)
    return row


def run_grid(run, cells, path, workers: int, label_keys) -> list[dict]:
    """``run(cell)`` (a row) for every cell on ``workers`` threads, each row
    kept by :func:`keep_row` as it finishes; the rows in the cells' order."""
    with ThreadPoolExecutor(workers) as pool:
        return list(pool.map(lambda c: keep_row(path, run(c), label_keys), cells))
