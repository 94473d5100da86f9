"""JSON results: :func:`write_json` (numpy arrays and scalars as lists and
numbers).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np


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
