"""CSV logs: a ``t, q_<joint>..., [v_<joint>...], tau_<joint>...`` header, or
any header with a column-mapping YAML (:class:`CsvColumns`).

Layer: numerics (no pydrake).
"""

from __future__ import annotations

import csv
import dataclasses
import io
from pathlib import Path

import numpy as np

from drakeft.logs.joint_log import JointLog, LogError, naming_file
from drakeft.logs.rows import clean_rows


@dataclasses.dataclass
class CsvColumns:
    """Which CSV columns hold what, for CSV files without drakeft's header.

    A YAML file with these keys (read_csv's ``columns``). Example::

        t: stamp_ns
        time_scale: 1e-9
        joint_names: [j1, j2]
        q: [pos1, pos2]
        v: [vel1, vel2]
        tau: [eff1, eff2]

    Attributes:
        t: the time column.
        time_scale: seconds per unit of the time column (1e-9 for nanoseconds).
        joint_names: the joint names, in the order of the lists below.
        q: the position column of each joint.
        v: the velocity column of each joint (empty: no velocities).
        tau: the torque column of each joint.
    """

    t: str = "t"
    time_scale: float = 1.0
    joint_names: list[str] = dataclasses.field(default_factory=list)
    q: list[str] = dataclasses.field(default_factory=list)
    v: list[str] = dataclasses.field(default_factory=list)
    tau: list[str] = dataclasses.field(default_factory=list)


def _load_columns(mapping: str | Path | CsvColumns | None) -> CsvColumns | None:
    if mapping is None or isinstance(mapping, CsvColumns):
        return mapping
    import yaml

    from drakeft.schema import load_yaml

    path = Path(mapping)
    if not path.is_file():
        raise LogError(f"{path}: column-mapping file not found")
    try:
        data = load_yaml(path.read_text(encoding="utf-8"))
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        at = f" at line {mark.line + 1}" if mark is not None else ""
        problem = getattr(err, "problem", None) or str(err).splitlines()[0]
        raise LogError(
            f"{path}: bad column mapping: invalid YAML{at} ({problem})"
        ) from err
    except UnicodeDecodeError as err:
        raise LogError(
            f"{path}: bad column mapping: not UTF-8 text (byte "
            f"0x{err.object[err.start]:02x} at offset {err.start})"
        ) from err
    except (RuntimeError, OSError) as err:
        raise LogError(f"{path}: bad column mapping: {err}") from err
    fields = {f.name for f in dataclasses.fields(CsvColumns)}
    if not isinstance(data, dict) or set(data) - fields:
        unknown = sorted(set(data) - fields) if isinstance(data, dict) else data
        raise LogError(
            f"{path}: bad column mapping: unknown keys {unknown} (use {sorted(fields)})"
        )
    for key in ("joint_names", "q", "v", "tau"):
        value = data.get(key, [])
        if not isinstance(value, list) or not all(
            isinstance(x, (str, int, float)) for x in value
        ):
            raise LogError(
                f"{path}: bad column mapping: '{key}' must be a list of column "
                f"names, got {value!r}"
            )
    if not isinstance(data.get("t", "t"), (str, int, float)):
        raise LogError(
            f"{path}: bad column mapping: 't' must be a column name, got {data['t']!r}"
        )
    try:
        time_scale = float(data.get("time_scale", 1.0))
    except (TypeError, ValueError):
        time_scale = np.nan
    if not (np.isfinite(time_scale) and time_scale > 0.0):
        raise LogError(
            f"{path}: bad column mapping: 'time_scale' must be a number > 0 (seconds "
            f"per unit of t), got {data.get('time_scale')!r}"
        )
    return CsvColumns(
        t=str(data.get("t", "t")),
        time_scale=time_scale,
        joint_names=[str(x) for x in data.get("joint_names", [])],
        q=[str(x) for x in data.get("q", [])],
        v=[str(x) for x in data.get("v", [])],
        tau=[str(x) for x in data.get("tau", [])],
    )


def _csv_rows(path: Path) -> tuple[list[str], list[tuple[int, list[str]]]]:
    """(header, [(line number, cells), ...]) of a UTF-8 CSV file (a byte-order
    mark skipped, blank lines left out); LogError naming the file otherwise."""
    try:
        raw = path.read_bytes()
    except OSError as err:
        raise LogError(f"{path}: cannot read ({err.strerror or err})") from err
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        line = raw[: err.start].count(b"\n") + 1
        raise LogError(
            f"{path}: not UTF-8 text (byte 0x{raw[err.start]:02x} on line {line}); "
            "save the CSV as UTF-8"
        ) from None
    reader = csv.reader(io.StringIO(text, newline=""))
    rows = []
    try:
        for cells in reader:
            if cells:
                rows.append((reader.line_num, cells))
    except csv.Error as err:
        limit = csv.field_size_limit()
        what = (
            f"a cell longer than {limit} characters"
            if "field larger" in str(err)
            else str(err)
        )
        raise LogError(
            f"{path}: line {reader.line_num}: {what}; not a CSV log?"
        ) from None
    if not rows:
        raise LogError(f"{path}: empty CSV file")
    header = [h.strip() for h in rows[0][1]]
    return header, rows[1:]


def read_csv(path: str | Path, columns: str | Path | CsvColumns | None = None):
    """Reads a CSV log; see the module docstring for the header or ``columns``.

    Rows whose cell count differs from the header's are removed and counted
    (never read shifted), like rows with a cell that is not a number.
    """
    path = Path(path)
    cols = _load_columns(columns)
    header, rows = _csv_rows(path)
    index = {h: i for i, h in enumerate(header)}
    if cols is None:
        names = [h[2:] for h in header if h.startswith("q_")]
        if "t" not in index or not names:
            raise LogError(
                f"{path}: missing columns: needs a header 't, q_<joint>..., "
                f"tau_<joint>...' (or a column-mapping YAML), got {header[:6]}"
            )
        has_v = any(h.startswith("v_") for h in header)
        cols = CsvColumns(
            t="t",
            joint_names=names,
            q=[f"q_{j}" for j in names],
            v=[f"v_{j}" for j in names] if has_v else [],
            tau=[f"tau_{j}" for j in names],
        )
    n = len(cols.q)
    if n == 0 or len(cols.tau) != n or (cols.v and len(cols.v) != n):
        raise LogError(
            f"{path}: the mapping needs as many q, tau (and v) columns, got "
            f"{len(cols.q)}, {len(cols.tau)}, {len(cols.v)}"
        )
    if cols.joint_names and len(cols.joint_names) != n:
        raise LogError(f"{path}: {len(cols.joint_names)} joint names for {n} joints")
    wanted = [cols.t, *cols.q, *cols.v, *cols.tau]
    missing = [c for c in wanted if c not in index]
    if missing:
        raise LogError(f"{path}: missing columns {missing}")
    twice = sorted({h for h in header if header.count(h) > 1 and h in wanted})
    if twice:
        raise LogError(f"{path}: columns {twice} appear more than once in the header")

    def number(s: str) -> float:
        try:
            return float(s)
        except ValueError:
            return np.nan  # empty or garbled cells: the row is removed and counted

    width = len(header)
    wrong = [(line, len(r)) for line, r in rows if len(r) != width]
    rows = [(line, r) for line, r in rows if len(r) == width]
    if not rows:
        raise LogError(
            f"{path}: no data rows"
            + (f" with the header's {width} cells" if wrong else "")
        )
    take = [index[c] for c in wanted]
    data = np.array([[number(r[i]) for i in take] for _, r in rows], dtype=float)
    lines = [line for line, _ in rows]
    t = data[:, 0] * float(cols.time_scale)
    q = data[:, 1 : 1 + n]
    v = data[:, 1 + n : 1 + 2 * n] if cols.v else None
    tau = data[:, -n:]
    issues = []
    if wrong:
        line, cells = wrong[0]
        issues.append(
            f"removed {len(wrong)} rows whose cell count differs from the header's "
            f"{width} (first: line {line}, {cells} cells; a decimal comma?)"
        )
    with naming_file(path):
        return clean_rows(
            t,
            q,
            tau,
            v=v,
            joint_names=cols.joint_names,
            source=path.name,
            removed_rows=len(wrong),
            issues=issues,
            row_name=lambda i: f"line {lines[i]}",
        )


def write_csv(log: JointLog, path: str | Path) -> None:
    """Writes ``log`` with drakeft's header (``t, q_<j>..., v_<j>..., tau_<j>...``)."""
    names = log.joint_names
    header = ["t"] + [f"q_{j}" for j in names]
    blocks = [log.t[:, None], log.q]
    if log.v is not None:
        header += [f"v_{j}" for j in names]
        blocks.append(log.v)
    header += [f"tau_{j}" for j in names]
    blocks.append(log.tau)
    np.savetxt(
        path,
        np.hstack(blocks),
        delimiter=",",
        header=",".join(header),
        comments="",
        fmt="%.17g",
    )
