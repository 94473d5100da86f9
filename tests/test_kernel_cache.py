"""numba's on-disk cache is keyed by every kernel source (drakeft._kernel_cache)."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import drakeft
from drakeft import _kernel_cache as dut


def _copy_package(tmp_path: Path) -> Path:
    src = Path(drakeft.__file__).resolve().parent
    dst = tmp_path / "drakeft"
    shutil.copytree(src, dst, ignore=shutil.ignore_patterns("__pycache__", "_data"))
    return dst


def test_key_changes_with_any_kernel_source_and_only_those(tmp_path):
    pkg = _copy_package(tmp_path)
    key = dut.source_key(pkg, numba_version="x")
    assert key == dut.source_key(pkg, numba_version="x")
    assert key != dut.source_key(pkg, numba_version="y")
    sources = {p.relative_to(pkg).as_posix() for p in dut.kernel_sources(pkg)}
    # Kernels that other modules' kernels inline live in these files.
    assert {"dynamics.py", "laws.py", "kernels/linalg.py"} <= sources
    linalg = pkg / "kernels" / "linalg.py"
    linalg.write_text(linalg.read_text() + "\n# an edit\n")
    assert dut.source_key(pkg, numba_version="x") != key
    key = dut.source_key(pkg, numba_version="x")
    # A file without numba code does not change the key.
    report = pkg / "report.py"
    assert "report.py" not in sources
    report.write_text(report.read_text() + "\n# an edit\n")
    assert dut.source_key(pkg, numba_version="x") == key


def test_numba_uses_the_keyed_folder_in_this_and_child_processes(tmp_path):
    import numba

    import drakeft.dynamics  # noqa: F401 - defines kernels

    expected = str(dut.cache_dir())
    assert numba.config.CACHE_DIR == expected
    assert dut.source_key() in expected
    code = "import drakeft, numba, os; print(numba.config.CACHE_DIR)"
    env = dict(os.environ)
    child = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env
    )
    assert child.stdout.strip() == expected, child.stderr
    # A NUMBA_CACHE_DIR of the user's own gets a drakeft subfolder.
    env["NUMBA_CACHE_DIR"] = str(tmp_path / "mine")
    env.pop("_DRAKEFT_NUMBA_CACHE_DIR", None)
    child = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env
    )
    assert child.stdout.strip() == str(
        tmp_path / "mine" / f"drakeft-{dut.source_key()}"
    )
