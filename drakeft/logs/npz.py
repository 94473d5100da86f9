"""NPZ logs: keys ``t``, ``q``, ``tau`` (required), ``v``, ``joint_names``, ``x``.

Layer: numerics (no pydrake).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from drakeft.logs.joint_log import JointLog, LogError, naming_file, real_array
from drakeft.logs.rows import clean_rows

_NPZ_KEYS = ("t", "q", "tau", "v", "x", "joint_names")


def read_npz(path: str | Path) -> JointLog:
    """Reads keys t, q, tau (required), v, joint_names, x (optional).

    Raises:
        LogError: naming the file (and the key): not an NPZ archive (empty, text,
            a lone .npy), truncated or corrupt, an object (pickled), complex or
            text array, missing keys.
    """
    path = Path(path)
    try:
        with path.open("rb") as f:
            magic = f.read(4)
    except OSError as err:
        raise LogError(f"{path}: cannot read ({err.strerror or err})") from err
    if not magic:
        raise LogError(f"{path}: empty file (0 bytes), not an NPZ archive")
    if magic[:2] != b"PK":
        what = "a single .npy array" if magic == b"\x93NUM" else f"it starts {magic!r}"
        raise LogError(
            f"{path}: not an NPZ archive (a zip of .npy arrays; {what}); "
            "use np.savez with keys t, q, tau"
        )
    try:
        data = np.load(path, allow_pickle=False)
    except Exception as err:  # zipfile, zlib and numpy raise their own types
        raise LogError(
            f"{path}: not a readable NPZ archive, truncated or corrupt "
            f"({type(err).__name__}: {err})"
        ) from err
    get = {}
    with data:
        missing = [key for key in ("t", "q", "tau") if key not in data.files]
        if missing:
            raise LogError(
                f"{path}: missing keys {missing} (has {sorted(data.files)}; "
                "needs t, q, tau, optional v, joint_names)"
            )
        for key in _NPZ_KEYS:
            if key not in data.files:
                continue
            try:
                get[key] = data[key]
            except ValueError as err:
                if "Object arrays" in str(err) or "pickle" in str(err):
                    raise LogError(
                        f"{path}: key '{key}' is an object (pickled) array, which "
                        "drakeft does not load; save numbers (and names as strings)"
                    ) from err
                raise LogError(f"{path}: key '{key}' cannot be read ({err})") from err
            except Exception as err:  # a damaged member: BadZipFile, zlib.error, ...
                raise LogError(
                    f"{path}: key '{key}' is truncated or corrupt "
                    f"({type(err).__name__}: {err})"
                ) from err
    where = f"{path}: key "
    for key in ("t", "q", "tau", "v", "x"):
        if key in get:
            get[key] = real_array(get[key], f"'{key}'", where)
    names = ()
    if "joint_names" in get:
        arr = get["joint_names"]
        if arr.dtype.kind not in "US":
            raise LogError(
                f"{path}: key 'joint_names' holds {arr.dtype} data, not strings"
            )
        names = tuple(str(s) for s in arr.reshape(-1))
    with naming_file(path):
        return clean_rows(
            get["t"],
            get["q"],
            get["tau"],
            v=get.get("v"),
            x=get.get("x"),
            joint_names=names,
            source=path.name,
            row_name=lambda i: f"t[{i}]",
        )


def write_npz(log: JointLog, path: str | Path) -> None:
    """Writes ``log`` with the keys read_npz reads."""
    data = dict(t=log.t, q=log.q, tau=log.tau, joint_names=np.array(log.joint_names))
    if log.v is not None:
        data["v"] = log.v
    if log.x is not None:
        data["x"] = log.x
    np.savez(path, **data)
