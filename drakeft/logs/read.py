"""``read_log``: a log in any supported format, chosen from the suffix or
``format``.

Layer: numerics (no pydrake).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from drakeft.logs.bag import read_bag
from drakeft.logs.csv_log import CsvColumns, read_csv
from drakeft.logs.joint_log import JointLog, LogError
from drakeft.logs.npz import read_npz

#: Values of ``format`` accepted by :func:`read_log` (``None`` = from the suffix).
LOG_FORMATS = ("npz", "csv", "bag")


def _format_of(path: Path) -> str:
    if path.is_dir() or path.suffix in (".bag", ".db3", ".mcap"):
        return "bag"
    if path.suffix == ".npz":
        return "npz"
    if path.suffix == ".csv":
        return "csv"
    raise LogError(
        f"{path}: unknown log format '{path.suffix}' (use --format with one of "
        f"{', '.join(LOG_FORMATS)}: .npz, .csv, .bag/.db3/.mcap or a ROS 2 bag folder)"
    )


def read_log(
    path: str | Path,
    format: str | None = None,
    *,
    columns: str | Path | CsvColumns | None = None,
    topic: str | None = None,
    joint_names: Sequence[str] = (),
) -> JointLog:
    """Reads a log in any supported format (``format`` None: from the suffix).

    Args:
        columns: a CSV column mapping (CsvColumns or its YAML file).
        topic: the JointState topic of a bag.
        joint_names: for bags, the joints to read (default: the first message's).

    Raises:
        LogError (a ValueError): a missing file, an unknown format, missing
            columns or keys, no usable rows; the message names the problem.
    """
    path = Path(path)
    if not path.exists():
        raise LogError(f"{path}: no such file")
    if format is None:
        format = _format_of(path)
    if format not in LOG_FORMATS:
        raise LogError(f"unknown log format {format!r}; use one of {LOG_FORMATS}")
    if format == "npz":
        return read_npz(path)
    if format == "csv":
        return read_csv(path, columns)
    return read_bag(path, topic=topic, joint_names=joint_names)
