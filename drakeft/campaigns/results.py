"""results.csv of a benchmark campaign: its columns, its header, its rows read
back strictly (a line drakeft did not write is refused), and the curve file name
of a cell.
"""

from __future__ import annotations

import csv
import io
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

from drakeft.campaigns.config import KEY_HASH_DIGITS, Cell
from drakeft.campaigns.errors import BenchmarkRefused

__all__ = [
    "COLUMNS",
    "HEADER",
    "ResultsScan",
    "curve_name",
    "foreign_header",
    "format_value",
    "parse_row",
    "read_results",
    "scan_results",
    "split_rows",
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
    "estimator_final_rel_error",
    "batch_ls_settled_rel_error",
    "floor_ratio",
    "num_parameters",
    "settings",
    "cpu_time_s",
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
    "estimator_final_rel_error",
    "batch_ls_settled_rel_error",
    "floor_ratio",
    "num_parameters",
    "cpu_time_s",
    "wall_time_s",
}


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
                    raise BenchmarkRefused(foreign_header(path, raw))
                scan.torn = 1 if lineno > 1 else 0
                break
            offset += len(raw)
            if lineno == 1:
                if raw.rstrip(b"\r\n") != HEADER.rstrip(b"\r\n"):
                    raise BenchmarkRefused(foreign_header(path, raw))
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


def foreign_header(path: Path, raw: bytes) -> str:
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


def format_value(value) -> str:
    if isinstance(value, float):
        return repr(float(value))
    return str(value)


def split_rows(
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
