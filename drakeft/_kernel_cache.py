"""Where numba keeps drakeft's compiled kernels: a folder keyed by their source.

numba's ``cache=True`` checks only the timestamp and size of the file that
defines a kernel. A kernel that calls (and so inlines) a kernel of another
module keeps its stale machine code when only the callee's file is edited.
drakeft therefore points numba's cache at a folder named after a SHA-256 of
the ``drakeft/kernels/`` package, where every numba kernel lives (issue 19),
plus the numba and Python versions: any edit to a kernel source gives a new,
empty folder, and all kernels are compiled afresh once; an edit anywhere else
(a docstring in ``io.py``) keeps the compiled kernels.

The folder is ``$DRAKEFT_KERNEL_CACHE`` if set, else
``$NUMBA_CACHE_DIR/drakeft-KEY`` if the user set NUMBA_CACHE_DIR, else
``$XDG_CACHE_HOME/drakeft/kernels/KEY`` (``~/.cache`` by default). It is outside
the package, so an installed (read-only) wheel caches too.

Imports nothing but the standard library: ``drakeft/__init__.py`` calls
:func:`configure` before any module that defines a kernel is imported.
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent
#: The subpackage that holds every numba kernel (and nothing else compiles).
KERNELS = "kernels"
#: Environment variable that records the NUMBA_CACHE_DIR configure() set, so a
#: child process (which inherits it) does not take it for the user's.
_OURS = "_DRAKEFT_NUMBA_CACHE_DIR"


def kernel_sources(package: Path = _PACKAGE) -> list[Path]:
    """The .py files of the package's kernels/ subpackage, sorted."""
    return sorted(
        p for p in (package / KERNELS).rglob("*.py") if "__pycache__" not in p.parts
    )


def source_key(package: Path = _PACKAGE, numba_version: str | None = None) -> str:
    """16 hex digits of SHA-256 over the kernel sources' relative paths and
    contents, numba's version and Python's version."""
    if numba_version is None:
        try:
            from importlib.metadata import version

            numba_version = version("numba")
        except Exception:  # noqa: BLE001 - no metadata: the key still covers sources
            numba_version = "unknown"
    digest = hashlib.sha256()
    digest.update(f"numba {numba_version}; python {sys.version}\n".encode())
    for path in kernel_sources(package):
        digest.update(path.relative_to(package).as_posix().encode() + b"\0")
        digest.update(path.read_bytes() + b"\0")
    return digest.hexdigest()[:16]


def cache_dir(package: Path = _PACKAGE) -> Path:
    """The cache folder for the current sources (see the module docstring)."""
    explicit = os.environ.get("DRAKEFT_KERNEL_CACHE")
    if explicit:
        return Path(explicit)
    key = source_key(package)
    user = os.environ.get("NUMBA_CACHE_DIR")
    if user and user != os.environ.get(_OURS):  # not one configure() set
        return Path(user) / f"drakeft-{key}"
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(
        os.path.expanduser("~"), ".cache"
    )
    return Path(base) / "drakeft" / "kernels" / key


def configure() -> Path:
    """Points numba's cache at :func:`cache_dir`; returns it.

    Sets NUMBA_CACHE_DIR for a numba imported later (and for worker processes),
    and numba.config.CACHE_DIR if numba is already imported.
    """
    path = cache_dir()
    os.environ["NUMBA_CACHE_DIR"] = os.environ[_OURS] = str(path)
    numba = sys.modules.get("numba")
    if numba is not None:
        numba.config.CACHE_DIR = str(path)
    return path
