"""numba's on-disk cache is keyed by the kernels package (drakeft._kernel_cache)."""

import ast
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
    # The key covers the kernels/ package, all of it and nothing else.
    sources = {p.relative_to(pkg).as_posix() for p in dut.kernel_sources(pkg)}
    expected = {
        p.relative_to(pkg).as_posix()
        for p in (pkg / "kernels").rglob("*.py")
        if "__pycache__" not in p.parts
    }
    assert sources == expected
    assert {"kernels/linalg.py", "kernels/slotine_li.py"} <= sources
    linalg = pkg / "kernels" / "linalg.py"
    linalg.write_text(linalg.read_text() + "\n# an edit\n")
    assert dut.source_key(pkg, numba_version="x") != key
    key = dut.source_key(pkg, numba_version="x")
    # A new kernel module changes it too.
    (pkg / "kernels" / "probe.py").write_text("X = 1\n")
    assert dut.source_key(pkg, numba_version="x") != key
    key = dut.source_key(pkg, numba_version="x")
    # An edit outside kernels/ does not (a docstring in drakeft.io, the regressor
    # classes that call the kernels).
    for name in ("io/__init__.py", "dynamics/inertial.py"):
        other = pkg / name
        other.write_text(other.read_text() + "\n# an edit\n")
        assert dut.source_key(pkg, numba_version="x") == key, name


def _defines_kernel(path: Path) -> list[str]:
    """Names of the functions in ``path`` that numba compiles: decorated with
    njit / jit / vectorize (bare or called, as ``numba.x`` or imported), or
    wrapped by a call of one of them."""
    compilers = {"njit", "jit", "vectorize", "guvectorize", "cfunc", "generated_jit"}

    def is_compiler(node) -> bool:
        if isinstance(node, ast.Call):
            node = node.func
        if isinstance(node, ast.Attribute):
            return node.attr in compilers
        return isinstance(node, ast.Name) and node.id in compilers

    found = []
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.FunctionDef) and any(
            is_compiler(d) for d in node.decorator_list
        ):
            found.append(node.name)
        elif (
            isinstance(node, ast.Call)
            and is_compiler(node.func)
            and node.args
            and isinstance(node.args[0], ast.Name | ast.Lambda)
        ):
            found.append(f"<call at line {node.lineno}>")
    return found


def test_the_kernel_finder_finds_every_form(tmp_path):
    probe = tmp_path / "probe.py"
    probe.write_text(
        "import numba\nfrom numba import njit\n"
        "@njit\ndef a(x):\n    return x\n"
        "@njit(cache=True)\ndef b(x):\n    return x\n"
        "@numba.njit(cache=True)\ndef c(x):\n    return x\n"
        "def d(x):\n    return x\n"
        "e = numba.njit(d)\n"
    )
    assert _defines_kernel(probe) == ["a", "b", "c", "<call at line 14>"]


def _kernels_outside() -> list[str]:
    pkg = Path(drakeft.__file__).resolve().parent
    return [
        f"{p.relative_to(pkg).as_posix()}: {name}"
        for p in sorted(pkg.rglob("*.py"))
        if "__pycache__" not in p.parts and p.parts[len(pkg.parts)] != dut.KERNELS
        for name in _defines_kernel(p)
    ]


def test_every_kernel_lives_in_the_kernels_package():
    # The cache key covers drakeft/kernels/ only: a kernel defined elsewhere would
    # keep stale machine code of the kernels it inlines.
    outside = _kernels_outside()
    assert not outside, "numba kernels outside drakeft/kernels/:\n" + "\n".join(outside)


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
